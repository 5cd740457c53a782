"""docker/: the image installs with the same script as CI, and the compose file is consistent.

There is no Docker engine on the CI machines, so the compose file is checked here by parsing it against
the deployment and the command line (and with `docker compose config` where the plugin exists).
"""
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from piperack.cli import run_cmd
from piperack.cli.main import COMMANDS
from piperack.deploy.spec import load_deployment
from piperack.launch import run as launch

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = ROOT / 'docker' / 'compose.yaml'


@pytest.fixture(scope='module')
def compose():
    return yaml.safe_load(COMPOSE.read_text())


def option(command, flag):
    return command[command.index(flag) + 1] if flag in command else None


def test_image_installs_with_the_ci_script():
    dockerfile = (ROOT / 'docker' / 'Dockerfile').read_text()
    assert 'RUN bash scripts/setup_env.sh' in dockerfile and 'FROM python:3.11' in dockerfile
    assert 'bash scripts/setup_env.sh' in (ROOT / 'Makefile').read_text()
    assert 'make test' in (ROOT / '.ci' / 'run').read_text()


def test_every_deployed_node_has_its_service_on_the_robot_network(compose):
    services = compose['services']
    deployment = load_deployment(ROOT / 'docker' / 'deployment.yaml')
    for host, spec in deployment.hosts.items():
        assert host in services, f'deployment host {host} has no compose service'
        service = services[host]
        assert service['networks']['robot']['ipv4_address'] == spec.address
        assert option(service['command'], '--host') == host
        assert (ROOT / option(service['command'], '--deployment')).resolve() == ROOT / 'docker' / 'deployment.yaml'
    placed = {n for h in deployment.hosts.values() for n in h.nodes}
    assert placed == {'plant_node', 'mpc_node', 'arm_controller_node', 'planner_node', 'recorder_node',
                      'zenoh_bridge_node'}
    # Monitoring services have no DDS route: they are not on the robot network.
    for name in ('zenoh_router', 'telemetry'):
        assert set(services[name]['networks']) == {'monitoring'}
    assert set(services['zenoh_bridge']['networks']) == {'robot', 'monitoring'}


def test_every_node_service_may_schedule_in_real_time(compose):
    """What a realtime run asks of the kernel (docs/SYSTEM.md): CAP_SYS_NICE, rtprio and locked memory."""
    deployment = load_deployment(ROOT / 'docker' / 'deployment.yaml')
    for host in deployment.hosts:
        service = compose['services'][host]
        assert 'SYS_NICE' in service['cap_add'], host
        assert service['ulimits']['rtprio'] == 99 and service['ulimits']['memlock'] == -1, host


def test_commands_scenarios_and_overrides_are_valid(compose, monkeypatch):
    subnets = {n: c['ipam']['config'][0]['subnet'] for n, c in compose['networks'].items()}
    assert set(subnets) == {'robot', 'monitoring'}
    monkeypatch.chdir(ROOT)  # the image's working directory is the repository's copy
    graphs = set()
    for name, service in compose['services'].items():
        command = service['command']
        assert command[0] == 'piperack' and command[1] in COMMANDS, f'{name}: unknown command {command[:2]}'
        if command[1] == 'run':
            args = run_cmd.parser().parse_args(command[2:])
            # The launcher's own preparation: ConfigError on any bad key or value of the service.
            scenario = launch.prepare(launch.RunOptions(scenario=args.scenario, overrides=args.overrides,
                                                        bridge=args.bridge, bag_dir=args.bag_dir))
            graphs.add(tuple(scenario.nodes))
        assert service.get('image') == 'piperack:latest'
    assert len(graphs) == 1, f'the services disagree on the graph: {graphs}'
    assert set(next(iter(graphs))) >= {'plant_node', 'mpc_node', 'arm_controller_node', 'planner_node',
                                       'recorder_node', 'zenoh_bridge_node'}
    assert compose['services']['plant']['build']['dockerfile'] == 'docker/Dockerfile'


def test_docker_compose_config_when_the_plugin_exists():
    docker = shutil.which('docker')
    if docker is None or subprocess.run([docker, 'compose', 'version'], capture_output=True).returncode != 0:
        pytest.skip('not run: the docker compose plugin is not installed here (the file is checked by '
                    'parsing above)')
    subprocess.run([docker, 'compose', '-f', str(COMPOSE), 'config', '--quiet'], check=True, timeout=60)
