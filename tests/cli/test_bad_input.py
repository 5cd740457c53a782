"""Every `piperack` command answers bad input in one line: a missing, wrong-kind, unreadable or malformed
file, directory, bag, endpoint or spec argument gives exit status 2 and one line on stderr naming the
argument, no traceback, and nothing written (piperack.cli.main).  Usage errors are argparse's: exit 2,
its usage and one error line naming the option.  Each case is the real command in a subprocess, run in
an empty working directory; the long jobs (bench, main, a sweep) are only given bad arguments."""
from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from piperack import resources

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
BAG = ROOT / 'bags' / 'samples' / 'case2_excerpt'
CASE1 = resources.config_path('case1_stabilization.yaml')
SPEC = resources.config_path('sweeps/case1_region.yaml')
DEPLOYMENT = resources.config_path('deployment_netns.yaml')
BANNER = 'pybullet build time:'   # printed by pybullet itself as it loads, before any argument is read
# This tree's piperack, whatever is installed and whatever relative PYTHONPATH the session has (the
# command runs in another working directory).
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / 'src'), os.environ.get('PYTHONPATH', '')]))


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nobody listens on (bound once by the kernel's choice, then closed)."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def inputs(where: Path) -> dict[str, str]:
    """The bad inputs, made in a new directory ``where``: name -> path."""
    where.mkdir()
    (where / 'plain.txt').write_text('not a directory\n')
    (where / 'bad.yaml').write_text('a: [1, 2\n')
    (where / 'binary.yaml').write_bytes(b'\xff\xfe\x00\x81')
    (where / 'bad.json').write_text('{not json')
    (where / 'list.json').write_text('[1, 2]\n')
    (where / 'suite.json').write_text('{"schema": 1, "machine": {}, "errors": {}}\n')
    (where / 'emptydir').mkdir()
    (where / 'notbag').mkdir()
    (where / 'notbag' / 'data.txt').write_text('x\n')
    (where / 'badbag').mkdir()
    (where / 'badbag' / 'metadata.yaml').write_text('rosbag2_bagfile_information: [\n')
    (where / 'otherbag').mkdir()
    (where / 'otherbag' / 'metadata.yaml').write_text('something: else\n')
    (where / 'locked.yaml').write_text('a: 1\n')
    (where / 'locked.yaml').chmod(0)
    names = ('plain.txt', 'bad.yaml', 'binary.yaml', 'bad.json', 'list.json', 'suite.json', 'emptydir', 'notbag',
             'badbag', 'otherbag', 'locked.yaml', 'missing')
    return {n.replace('.', '_'): str(where / n) for n in names} | {'port': str(free_port())}


# (id, arguments with {name} for the inputs above, the text the line must contain: the argument)
CASES = [
    ('analyze missing bag', ['analyze', '{missing}'], '{missing}'),
    ('analyze a file', ['analyze', '{plain_txt}'], '{plain_txt}'),
    ('analyze a directory not a bag', ['analyze', '{notbag}'], '{notbag}'),
    ('analyze metadata not YAML', ['analyze', '{badbag}'], '{badbag}'),
    ('analyze metadata not rosbag2', ['analyze', '{otherbag}'], '{otherbag}'),
    ('analyze --out a file', ['analyze', str(BAG), '--out', '{plain_txt}'], '--out {plain_txt}'),
    ('analyze --plan missing', ['analyze', str(BAG), '--out', 'out', '--plan', '{missing}'], '{missing}'),
    ('analyze --plan not JSON', ['analyze', str(BAG), '--out', 'out', '--plan', '{bad_json}'], '{bad_json}'),
    ('replay missing bag', ['replay', '{missing}'], '{missing}'),
    ('replay an empty directory', ['replay', '{emptydir}'], '{emptydir}'),
    ('replay a file', ['replay', '{plain_txt}'], '{plain_txt}'),
    ('replay --topics not a regex', ['replay', str(BAG), '--topics', '(x'], '--topics'),
    ('replay --namespace', ['replay', str(BAG), '--namespace', '9bad'], '--namespace'),
    ('bag augment missing bag', ['bag', 'augment', '{missing}'], '{missing}'),
    ('bag augment a file', ['bag', 'augment', '{plain_txt}'], '{plain_txt}'),
    ('bag augment --out a file', ['bag', 'augment', str(BAG), '--out', '{plain_txt}'], '--out {plain_txt}'),
    ('bag augment --urdf missing', ['bag', 'augment', str(BAG), '--out', 'out', '--urdf', '{missing}'],
     '--urdf {missing}'),
    ('model --config missing', ['model', '--config', '{missing}'], '{missing}'),
    ('model --config a directory', ['model', '--config', '{emptydir}'], '{emptydir}'),
    ('model --config not YAML', ['model', '--config', '{bad_yaml}'], '{bad_yaml}'),
    ('model --config not text', ['model', '--config', '{binary_yaml}'], '{binary_yaml}'),
    ('model --config unreadable', ['model', '--config', '{locked_yaml}'], '{locked_yaml}'),
    ('plant --config missing', ['plant', '--config', '{missing}'], '{missing}'),
    ('plant --config not YAML', ['plant', '--config', '{bad_yaml}'], '{bad_yaml}'),
    ('urdf --config not YAML', ['urdf', '--config', '{bad_yaml}', '--out', 'out'], '{bad_yaml}'),
    ('urdf --out a file', ['urdf', '--out', '{plain_txt}'], '--out {plain_txt}'),
    ('plan missing scenario', ['plan', '{missing}', '--out', 'out'], '{missing}'),
    ('plan scenario not YAML', ['plan', '{bad_yaml}', '--out', 'out'], '{bad_yaml}'),
    ('plan --out a file', ['plan', str(CASE1), '--out', '{plain_txt}'], '--out {plain_txt}'),
    ('plan --set not YAML', ['plan', str(CASE1), '--out', 'out', '--set', 'timing.mode=[given'], '--set'),
    ('assist missing scenario', ['assist', '{missing}'], '{missing}'),
    ('assist scenario not YAML', ['assist', '{bad_yaml}'], '{bad_yaml}'),
    ('assist --out a directory', ['assist', str(CASE1), '--out', '{emptydir}'], '--out {emptydir}'),
    ('sweep missing spec', ['sweep', '{missing}', '--out', 'out'], '{missing}'),
    ('sweep spec not YAML', ['sweep', '{bad_yaml}', '--out', 'out'], '{bad_yaml}'),
    ('sweep --out a file', ['sweep', str(SPEC), '--out', '{plain_txt}'], '--out {plain_txt}'),
    ('sweep --workers 0', ['sweep', str(SPEC), '--out', 'out', '--workers', '0'], '--workers'),
    ('sweep --address no scheduler', ['sweep', str(SPEC), '--out', 'out', '--address', 'tcp://127.0.0.1:{port}'],
     '--address tcp://127.0.0.1:{port}'),
    ('sweep --address malformed', ['sweep', str(SPEC), '--out', 'out', '--address', 'nowhere'], '--address nowhere'),
    ('bench --from-json missing', ['bench', '--from-json', '{missing}'], '--from-json {missing}'),
    ('bench --from-json a directory', ['bench', '--from-json', '{emptydir}'], '--from-json {emptydir}'),
    ('bench --from-json not JSON', ['bench', '--from-json', '{bad_json}'], '--from-json {bad_json}'),
    ('bench --from-json not a suite', ['bench', '--from-json', '{list_json}'], '--from-json {list_json}'),
    ('bench --from-json suite lacking results', ['bench', '--from-json', '{suite_json}', '--doc', 'P.md'],
     '--from-json {suite_json}'),
    ('run missing scenario', ['run', '{missing}'], '{missing}'),
    ('run scenario a directory', ['run', '{emptydir}'], '{emptydir}'),
    ('run scenario not YAML', ['run', '{bad_yaml}'], '{bad_yaml}'),
    ('run --run-dir a file', ['run', str(CASE1), '--run-dir', '{plain_txt}'], '--run-dir {plain_txt}'),
    ('run --bag-dir a file', ['run', str(CASE1), '--run-dir', 'r', '--bag-dir', '{plain_txt}'],
     '--bag-dir {plain_txt}'),
    ('run --bridge not YAML', ['run', str(CASE1), '--run-dir', 'r', '--bridge', '{bad_yaml}'], '{bad_yaml}'),
    ('run --deployment missing', ['run', str(CASE1), '--run-dir', 'r', '--deployment', '{missing}', '--host', 'a'],
     '{missing}'),
    ('run --set not YAML', ['run', str(CASE1), '--run-dir', 'r', '--set', 'mpc.horizon=[1'], '--set'),
    ('run --set-at no time', ['run', str(CASE1), '--run-dir', 'r', '--set-at', 'mpc.wheel_torque_limit=0.5'],
     'expected T:KEY=VALUE'),
    ('run --set-at fixed parameter', ['run', str(CASE1), '--run-dir', 'r', '--set-at', '1:mpc.horizon=3'],
     'mpc.horizon is not a live parameter'),
    ('run --set-at out of range', ['run', str(CASE1), '--run-dir', 'r', '--set-at', '1:mpc.wheel_torque_limit=2'],
     'plant_node:plant.wheel_torque_limit = 1'),
    ('run --set-at wrong length', ['run', str(CASE1), '--run-dir', 'r', '--set-at',
                                   '1:scenario.force_reference.levels_N=[1.0,2.0]'], 'expected 3 values'),
    ('run --allow-parameters without --foxglove', ['run', str(CASE1), '--run-dir', 'r', '--allow-parameters'],
     '--allow-parameters needs --foxglove'),
    ('main --run-dir a file', ['main', '--run-dir', '{plain_txt}'], '--run-dir {plain_txt}'),
    ('deploy missing deployment', ['deploy', 'env', '{missing}', 'host'], '{missing}'),
    ('deploy deployment not YAML', ['deploy', 'env', '{bad_yaml}', 'host'], '{bad_yaml}'),
    ('deploy --workdir a file', ['deploy', 'env', str(DEPLOYMENT), 'robot', '--workdir', '{plain_txt}'],
     '--workdir {plain_txt}'),
    ('telemetry unreachable router', ['telemetry', '--connect', 'tcp/127.0.0.1:{port}', '--timeout', '1'],
     'tcp/127.0.0.1:{port}'),
    ('telemetry malformed endpoint', ['telemetry', '--connect', 'nowhere'], 'nowhere'),
    ('telemetry --config missing', ['telemetry', '--connect', 'tcp/127.0.0.1:{port}', '--config', '{missing}'],
     '{missing}'),
    ('telemetry --plot-file a directory', ['telemetry', '--connect', 'tcp/127.0.0.1:{port}', '--plot-file',
                                           '{emptydir}'], '--plot-file {emptydir}'),
    ('zenoh-router malformed --listen', ['zenoh-router', '--listen', 'nowhere'], '--listen'),
    ('zenoh-router --config missing', ['zenoh-router', '--config', '{missing}'], '{missing}'),
    ('foxglove --port', ['foxglove', '--port', '70000'], '--port'),
    ('foxglove --rate', ['foxglove', '--rate', '0'], '--rate'),
    ('foxglove --namespace', ['foxglove', '--namespace', '9bad'], '--namespace'),
]

USAGE = [
    ('run without a scenario', ['run'], 'scenario'),
    ('plan without --out', ['plan', str(CASE1)], '--out'),
    ('model --theta0 not a number', ['model', '--theta0', 'abc'], '--theta0'),
    ('sweep without --out', ['sweep', str(SPEC)], '--out'),
    ('telemetry without --connect', ['telemetry'], '--connect'),
    ('bag without a tool', ['bag'], 'command'),
    ('run --mode unknown', ['run', str(CASE1), '--mode', 'fast'], '--mode'),
]


def tree(where: Path) -> list[str]:
    return sorted(str(p.relative_to(where)) for p in where.rglob('*'))


def piperack(tmp_path: Path, template: list[str]) -> tuple[subprocess.CompletedProcess, list[str], dict[str, str]]:
    """Run the command in an empty working directory beside its inputs: the process, its stderr lines
    (pybullet's banner left out) and the inputs; asserts that nothing was written anywhere."""
    given = inputs(tmp_path / 'given')
    before = tree(tmp_path)
    work = tmp_path / 'work'
    work.mkdir()
    proc = subprocess.run([sys.executable, '-m', 'piperack.cli.main', *(a.format(**given) for a in template)],
                          cwd=work, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL, env=ENV)
    work.rmdir()   # fails if the command left anything in its working directory
    assert tree(tmp_path) == before
    return proc, [line for line in proc.stderr.splitlines() if line.strip() and not line.startswith(BANNER)], given


@pytest.mark.parametrize('template, names', [(t, n) for _, t, n in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_naming_the_argument(tmp_path, template, names):
    if any('{locked_yaml}' in a for a in template) and os.geteuid() == 0:
        pytest.skip('root reads a file whatever its mode')
    proc, lines, given = piperack(tmp_path, template)
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1, proc.stderr
    assert names.format(**given) in lines[0], lines[0]
    assert 'Traceback' not in proc.stdout + proc.stderr


@pytest.mark.parametrize('template, names', [(t, n) for _, t, n in USAGE], ids=[c[0] for c in USAGE])
def test_usage_errors_are_argparse_s(tmp_path, template, names):
    proc, lines, _ = piperack(tmp_path, template)
    assert proc.returncode == 2, proc.stderr
    assert lines[0].startswith('usage: piperack') and 'error:' in lines[-1] and names in lines[-1], proc.stderr
    assert 'Traceback' not in proc.stdout + proc.stderr
