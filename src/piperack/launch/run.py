"""One run of a scenario: validate, start every node as its own process, supervise, summarise.

Sequence: load the scenario and apply the overrides (ConfigError before anything starts) -> write the
effective scenario to RUN_DIR/scenario.yaml (every node reads it with --params-file) -> start the
launcher's monitor node and the node processes in an isolated ROS domain -> wait until every edge of
the topic contract is connected -> follow the sim clock until the plant reports the scenario finished
-> stop every node -> RUN_DIR/summary.json from piperack.metrics.summarize.

The run fails (RunFailed, the message names the node and quotes its last log lines) when a node exits
before the end, the graph does not connect within ``startup_timeout_s``, or sim time stops advancing.
A node named with ``--restart`` (RunOptions.restart: the MPC, the arm controller, the planner, the
bridge) that dies once sim time has started is started again instead (same parameter file, same ROS
domain; its log so far rotated to ``logs/<node>.<n>.log``), at most RESTART_LIMIT times per node; each
restart is said and listed in summary.json ``restarts``.
"""
from __future__ import annotations

import json
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import rclpy

from piperack import interface, metrics
from piperack.core import config
from piperack.core.config import ConfigError
from piperack.deploy.spec import Deployment, dds_environment, load_deployment
from piperack.interface import RunParams
from piperack.launch import report
from piperack.launch import scenario as scn
from piperack.launch.monitor import SERIES_TOPICS, Monitor
from piperack.launch.supervisor import Supervisor, describe_exit, isolated_env

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_CONFIG = 2
EXIT_INTERRUPTED = 130
SERIES_FILE = 'series.npz'
NODES_FILE = 'nodes.json'
DISCOVERY_S = 1.0  # wall time to discover a foreign run in the domain before starting
# Nodes whose restart mid-run continues the run: the controllers rebuild their state from the next
# measurement, the planner re-publishes the same (deterministic) plan, the bridge holds no state.  The
# plant owns sim time and the physics, the recorder its bag: their restart would not continue the run.
RESTARTABLE = (interface.MPC, interface.ARM, interface.PLANNER, interface.BRIDGE)
RESTART_LIMIT = 3  # restarts of one node per run: a node dying again and again is a failure


class RunFailed(RuntimeError):
    pass


@dataclass
class RunOptions:
    scenario: Path
    overrides: list[str] = field(default_factory=list)
    mode: str | None = None
    duration: float | None = None
    bag_dir: Path | None = None
    bridge: Path | None = None
    run_dir: Path | None = None
    domain_id: int | None = None
    deployment: Path | None = None
    host: str | None = None
    progress: Callable[..., None] | None = None   # (sim t, duration, real-time factor, final)
    say: Callable[[str], None] = print
    restart: tuple[str, ...] = ()                 # nodes restarted when they die mid-run (--restart)
    namespace: str = ''                           # every topic of the run under /<namespace>/ (--namespace)
    foxglove: int | None = None                   # the Foxglove live view's WebSocket port (--foxglove)


@dataclass
class RunResult:
    run_dir: Path
    summary: dict[str, Any]
    exit_code: int
    message: str = ''


def prepare(options: RunOptions) -> scn.Scenario:
    """The effective scenario: file (+ the bridge's block for --bridge) + --set + --duration/--mode,
    the recorder's block for --bag-dir (bag BAG_DIR/<scenario>-<time>-<pid>), validated (ConfigError)."""
    assignments = list(options.overrides)
    if options.duration is not None:
        assignments.append(f'run.duration={options.duration!r}')
    if options.mode is not None:
        assignments.append(f'run.mode={options.mode}')
    scenario = scn.load_scenario(options.scenario)
    if options.bridge is not None:  # the bridge's block from its own file, before the overrides
        bridge = config.read_parameter_file(options.bridge).get(interface.BRIDGE)
        if bridge is None:
            raise ConfigError(f'{options.bridge}: no "{interface.BRIDGE}" block')
        scenario.blocks[interface.BRIDGE] = config.merge(bridge, scenario.blocks.get(interface.BRIDGE, {}))
    scenario = scn.apply_overrides(scenario, assignments)
    if options.bag_dir is not None:
        plant = scenario.parameters(interface.PLANT).get('plant', {})
        scenario.blocks[interface.RECORDER] = {
            **scenario.blocks.get(interface.RECORDER, {}),
            'bag_path': str((Path(options.bag_dir) / run_name(options.scenario)).resolve()),
            'scenario': scenario.path.name, 'overrides': json.dumps(scenario.overrides),
            'seed': int(plant.get('noise', {}).get('seed', 0))}
    if options.foxglove is not None:
        scenario.blocks[interface.FOXGLOVE] = {**scenario.blocks.get(interface.FOXGLOVE, {}), 'port': options.foxglove}
    shared = scenario.blocks.setdefault(scn.SHARED_NODE, {})
    # The effective scenario lives in RUN_DIR: keep file references relative to the original file.
    described = shared.get('scenario', {})
    if isinstance(described, dict) and isinstance(described.get('description_file'), str):
        described['description_file'] = str((scenario.path.parent / described['description_file']).resolve())
    shared.setdefault(scn.RUN_SECTION, {})['nodes'] = scenario.nodes + [interface.LAUNCHER]
    _check_agreement(scenario, scn.validate(scenario))
    return scenario


# Values two nodes must agree on: (node, section, attribute path) pairs.
AGREEMENT = (
    ((interface.PLANT, 'plant', 'initial_theta'), (interface.ARM, 'scenario', 'initial_theta')),
    ((interface.PLANT, 'plant', 'wheel_torque_limit'), (interface.MPC, 'mpc', 'wheel_torque_limit')),
    ((interface.PLANT, 'plant', 'noise.seed'), (interface.ARM, 'scenario', 'seed')),
)


def _check_agreement(scenario: scn.Scenario, built: dict) -> None:
    """A ConfigError when a value duplicated in two sections differs (e.g. --set of only one)."""
    def value(node: str, section: str, path: str):
        obj = built[node][section]
        for part in path.split('.'):
            obj = getattr(obj, part)
        return obj
    for a, b in AGREEMENT:
        va, vb = value(*a), value(*b)
        if va != vb:
            raise ConfigError(f'{scenario.path}: {a[1]}.{a[2]} = {va!r} but {b[1]}.{b[2]} = {vb!r}: they must '
                              f'agree (set both)')


def default_domain() -> int:
    """ROS_DOMAIN_ID of a run without --domain-id: 90..101, from the process id (the tests use 1..60;
    101 is the largest domain whose DDS ports stay below Linux's ephemeral range)."""
    return 90 + os.getpid() % 12


def run_name(scenario: Path) -> str:
    return f'{scenario.stem}-{time.strftime("%Y%m%d-%H%M%S")}-{os.getpid()}'


def default_run_dir(scenario: Path) -> Path:
    return Path('runs') / run_name(scenario)


def _failure(proc, sim_t: float | None, again: str = '') -> str:
    at = f' at sim time {sim_t:.2f} s' if sim_t is not None else ' before the simulation started'
    tail = '\n'.join(f'    {line}' for line in proc.tail()) or '    (empty log)'
    return (f'node "{proc.name}" died ({describe_exit(proc.returncode)}){again}{at}; last lines of '
            f'{proc.log_path}:\n{tail}')


@dataclass
class Restarter:
    """The nodes of ``--restart``: start a dead one again with the same module, parameter file and
    environment (so the same ROS domain), in its place in the start order."""

    supervisor: Supervisor
    params_file: Path
    nodes: frozenset[str]
    say: Callable[[str], None]
    events: list[dict[str, Any]] = field(default_factory=list)

    def count(self, name: str) -> int:
        return sum(e['node'] == name for e in self.events)

    def restart(self, proc, sim_t: float | None) -> bool:
        """Start ``proc``'s node again; False when it is not restartable (or its limit is reached)."""
        if proc.name not in self.nodes or self.count(proc.name) >= RESTART_LIMIT:
            return False
        n = self.count(proc.name) + 1
        proc.log.close()
        rotated = proc.log_path.with_name(f'{proc.name}.{n}.log')
        proc.log_path.rename(rotated)
        processes = self.supervisor.processes
        index = processes.index(proc)
        new = self.supervisor.start(proc.name, interface.NODE_MODULES[proc.name], self.params_file)
        processes.remove(new)
        processes[index] = new
        self.events.append({'node': proc.name, 'exit': describe_exit(proc.returncode),
                            'sim_time_s': sim_t, 'old_log': str(rotated), 'pid': new.popen.pid})
        at = f'{sim_t:.2f} s' if sim_t is not None else '-'
        self.say(f'node "{proc.name}" died ({describe_exit(proc.returncode)}) at sim time {at}: restarted '
                 f'(restart {n} of at most {RESTART_LIMIT}, pid {new.popen.pid}; its log so far: {rotated.name})')
        write_nodes(self.supervisor, self.supervisor.run_dir, self.events)
        return True


def write_nodes(supervisor: Supervisor, run_dir: Path, restarts: list[dict[str, Any]] = ()) -> None:
    """RUN_DIR/nodes.json: pid and log of every node process now running, and its restarts so far."""
    (run_dir / NODES_FILE).write_text(json.dumps(
        {p.name: {'pid': p.popen.pid, 'log': str(p.log_path), 'restarts': sum(e['node'] == p.name for e in restarts)}
         for p in supervisor.processes}, indent=2))


def check_restart(names: tuple[str, ...], nodes: list[str]) -> frozenset[str]:
    """The nodes of ``--restart``: each a node of the run and restartable (ConfigError otherwise)."""
    for name in names:
        if name not in RESTARTABLE:
            raise ConfigError(f'--restart {name}: only {", ".join(RESTARTABLE)} can be restarted mid-run '
                              f'(the plant owns sim time, the recorder its bag)')
        if name not in nodes:
            raise ConfigError(f'--restart {name}: not a node of this run (nodes: {", ".join(nodes)})')
    return frozenset(names)


def run(options: RunOptions) -> RunResult:
    """Run the scenario; raises ConfigError for a bad scenario/override, otherwise returns a result."""
    scenario = prepare(options)
    restartable = check_restart(tuple(options.restart), scenario.nodes)
    try:
        namespace = interface.check_namespace(options.namespace)
    except ValueError as exc:
        raise ConfigError(f'--namespace: {exc}') from None
    params = scenario.run_params()
    run_dir = (options.run_dir or default_run_dir(options.scenario)).resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    deployment = _deployment(options, scenario.nodes)
    local_nodes = [n for n in scenario.nodes if deployment is None or deployment.host_of(n) == options.host]
    params_file = scenario.write(run_dir / 'scenario.yaml', namespace)
    if deployment is not None:
        domain = deployment.domain_id
        env = {**isolated_env(domain, run_dir), **dds_environment(deployment, options.host, run_dir)}
    else:
        domain = options.domain_id if options.domain_id is not None else default_domain()
        env = isolated_env(domain, run_dir)
    for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOG_DIR', 'ROS_STATIC_PEERS',
                'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE', 'RMW_IMPLEMENTATION'):
        if key in env:
            os.environ[key] = env[key]
    os.environ.pop('ROS_LOCALHOST_ONLY', None)  # rclpy reads the domain at init, below

    interrupted = {'flag': False}

    def on_sigint(signum, frame):
        interrupted['flag'] = True

    previous = signal.signal(signal.SIGINT, on_sigint)
    rclpy.init(args=[], signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    monitor = Monitor(namespace)
    monitor.start()
    supervisor = Supervisor(run_dir, env, namespace)
    say = options.say
    restarter = Restarter(supervisor, params_file, restartable, say)
    message, code = '', EXIT_OK
    wall0 = time.monotonic()
    cpu_start = time.process_time()
    cpu_marks: dict[str, dict[str, float]] = {}   # 'stepping': CPU when sim time started (see _follow)
    try:
        if deployment is None:  # a deployment's domain holds the other hosts' nodes by design
            _check_domain_free(monitor, domain)
        for node in local_nodes:
            supervisor.start(node, interface.NODE_MODULES[node], params_file)
        write_nodes(supervisor, run_dir)
        where = f', host {options.host} of {options.deployment}' if deployment is not None else ''
        under = f', namespace {namespace}' if namespace else ''
        say(f'run dir {run_dir}  (ROS_DOMAIN_ID={domain}{where}{under}, nodes: {", ".join(local_nodes)})')
        _wait_connected(monitor, supervisor, set(scenario.nodes), params.startup_timeout_s, interrupted, say)
        if interface.PLANT in local_nodes:  # only the plant's own launcher starts the run: it must see step 0
            monitor.start_run()
        _follow(monitor, supervisor, params, options, interrupted, say, restarter,
                lambda: cpu_marks.setdefault('stepping', cpu_seconds(supervisor, cpu_start)))
    except RunFailed as exc:
        message, code = str(exc), EXIT_FAILED
    except KeyboardInterrupt:
        message, code = 'interrupted (Ctrl-C)', EXIT_INTERRUPTED
    finally:
        if interrupted['flag'] and code == EXIT_OK:
            message, code = 'interrupted (Ctrl-C)', EXIT_INTERRUPTED
        time.sleep(0.2)  # let the last samples in flight arrive
        wall = monitor.last_clock_wall - monitor.first_clock_wall if monitor.first_clock_wall else None
        rows = monitor.snapshot_rows()
        cpu_end = cpu_seconds(supervisor, cpu_start)
        _print_events(monitor, say)
        supervisor.stop_all()
        monitor.stop()
        rclpy.try_shutdown()
        signal.signal(signal.SIGINT, previous)
    summary = _summary(scenario, rows, wall, run_dir, message, time.monotonic() - wall0, restarter.events)
    stepping = cpu_marks.get('stepping', {})
    summary['cpu_ms_per_step'] = cpu_ms_per_step(
        {name: c - stepping.get(name, 0.0) for name, c in cpu_end.items()}, len(rows.get('truth', ())) - 1)
    verdict = realtime_verdict(summary)
    if verdict:
        summary['realtime_verdict'] = verdict
        say(verdict)
    save_series(rows, run_dir / SERIES_FILE)
    report.write(summary, run_dir / 'summary.json')
    return RunResult(run_dir, summary, code, message)


# Share of missed periods above which a realtime run did not keep real time (its results are not
# those of the control law at its rate: the plant held commands or waited).
REALTIME_MISS_LIMIT = 0.005


def realtime_verdict(summary: dict[str, Any]) -> str | None:
    """The loud line of a realtime run that missed more than REALTIME_MISS_LIMIT of its deadlines."""
    misses, steps = summary.get('deadline_misses'), summary.get('steps')
    if summary.get('mode') != 'realtime' or not misses or not steps or misses <= REALTIME_MISS_LIMIT * steps:
        return None
    return (f'REAL TIME NOT KEPT: {misses} of {steps} periods ({100 * misses / steps:.1f} %) missed their '
            f'deadline (limit {100 * REALTIME_MISS_LIMIT:g} %); CPU per period: '
            f'{summary.get("cpu_ms_per_step", {}).get("total", float("nan")):.1f} ms of the machine\'s '
            f'{10.0 * os.cpu_count():.0f} ms. The numbers above are not the control law at its rate.')


def _deployment(options: RunOptions, nodes: list[str]) -> Deployment | None:
    """The deployment of a multi-host run (None for a single-host run); every scenario node must be
    placed on one of its hosts (ConfigError otherwise)."""
    if options.deployment is None:
        if options.host is not None:
            raise ConfigError('--host needs --deployment')
        return None
    if options.host is None:
        raise ConfigError(f'--deployment {options.deployment} needs --host (one of its hosts)')
    if options.domain_id is not None:
        raise ConfigError('--domain-id and --deployment both set the ROS domain: use the deployment\'s domain_id')
    deployment = load_deployment(options.deployment)
    if options.host not in deployment.hosts:
        raise ConfigError(f'{options.deployment}: --host {options.host}: unknown host '
                          f'(hosts: {", ".join(sorted(deployment.hosts))})')
    for node in nodes:
        try:
            deployment.host_of(node)
        except KeyError as exc:
            raise ConfigError(f'{options.deployment}: {exc.args[0]}') from exc
    return deployment


def _wait_connected(monitor, supervisor, running, timeout, interrupted, say) -> None:
    t0 = time.monotonic()
    missing = interface.expected_edges(running)
    while time.monotonic() - t0 < timeout:
        _check_alive(supervisor, monitor)
        if interrupted['flag']:
            raise KeyboardInterrupt
        missing = monitor.missing_edges(running)
        if not missing:
            say(f'graph connected in {time.monotonic() - t0:.1f} s '
                f'({len(interface.expected_edges(running | {interface.LAUNCHER}))} topic edges)')
            return
        time.sleep(0.1)
    shown = '; '.join(f'{t}: {p} -> {s}' for t, p, s in missing[:6])
    raise RunFailed(f'the graph did not connect within {timeout:.0f} s; missing: {shown}')


def _check_domain_free(monitor, domain: int) -> None:
    """Refuse a ROS domain another run is using (its nodes would answer ours)."""
    time.sleep(DISCOVERY_S)
    names = monitor.get_node_names()
    launchers = {interface.LAUNCHER} if names.count(interface.LAUNCHER) > 1 else set()
    foreign = sorted({n for n in names if n in interface.NODE_MODULES} | launchers)
    if foreign:
        raise RunFailed(f'ROS_DOMAIN_ID={domain} is in use by another run (found {", ".join(foreign)}); '
                        f'choose another with --domain-id')


def _check_alive(supervisor, monitor, restarter: Restarter | None = None) -> None:
    """RunFailed when a node has died, unless ``restarter`` (sim time running) starts it again."""
    if monitor.count_publishers(interface.CLOCK) > 1:
        # The same refusal as _check_domain_free's, found later when discovery was slower than its wait.
        raise RunFailed(f'ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "?")} is in use by another run (found '
                        f'a second plant publishing {monitor.resolve_topic_name(interface.CLOCK)}); choose another '
                        'with --domain-id')
    sim = monitor.sim_ns / 1e9 if monitor.sim_ns is not None else None
    for proc in supervisor.dead():
        if restarter is None or sim is None or not restarter.restart(proc, sim):
            again = restarter is not None and sim is not None and proc.name in restarter.nodes
            raise RunFailed(_failure(proc, sim, f' again after {RESTART_LIMIT} restarts' if again else ''))


def _print_events(monitor, say) -> None:
    for ev in monitor.take_events():
        if ev.level != 'OK':
            say(f'[{ev.node}] {ev.level}: {ev.message}')


def _follow(monitor, supervisor, params: RunParams, options, interrupted, say, restarter,
            on_stepping: Callable[[], object]) -> None:
    """Until the plant says the scenario finished; ``on_stepping()`` once sim time runs."""
    stall_limit = 3.0 * params.lockstep_timeout_s + 10.0
    last_ns, last_change = None, time.monotonic()
    while monitor.finished is None:
        if monitor.sim_ns is not None:
            on_stepping()
        _check_alive(supervisor, monitor, restarter)
        if interrupted['flag']:
            raise KeyboardInterrupt
        _print_events(monitor, say)
        now = time.monotonic()
        sim_ns = monitor.sim_ns
        if sim_ns != last_ns:
            last_ns, last_change = sim_ns, now
        elif sim_ns is not None and now - last_change > stall_limit:
            raise RunFailed(f'sim time stalled at {sim_ns / 1e9:.2f} s for {stall_limit:.0f} s of wall time')
        if options.progress is not None and sim_ns is not None:
            wall = (monitor.last_clock_wall or now) - (monitor.first_clock_wall or now)
            options.progress(sim_ns / 1e9, params.duration, sim_ns / 1e9 / wall if wall > 0 else None)
        time.sleep(0.1)
    if options.progress is not None and monitor.sim_ns is not None:  # the bar's last state, and its newline
        wall = (monitor.last_clock_wall or 0.0) - (monitor.first_clock_wall or 0.0)
        options.progress(monitor.sim_ns / 1e9, params.duration, monitor.sim_ns / 1e9 / wall if wall > 0 else None,
                         True)
    _print_events(monitor, say)
    fin = monitor.finished
    # The controllers answer the last state too: wait for their status of it (bounded).
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        counts = {k: len(v) for k, v in monitor.snapshot_rows().items()}
        if counts['mpc'] >= counts['truth'] and counts['arm'] >= counts['truth']:
            break
        time.sleep(0.05)
    say(f'scenario finished: {fin.message}')


def cpu_seconds(supervisor: Supervisor, launcher_start: float) -> dict[str, float]:
    """CPU time [s] used so far by every running node process (a restarted node: its current process
    only) and by this launcher since ``launcher_start`` (time.process_time of the run's start)."""
    out = {p.name: c for p in supervisor.processes if (c := p.cpu_seconds()) is not None}
    out[interface.LAUNCHER] = time.process_time() - launcher_start
    return out


def cpu_ms_per_step(cpu: dict[str, float], steps: int) -> dict[str, float | None]:
    """CPU [ms] per control step of each process while the scenario steps (``cpu``: seconds from
    the start of sim time to its end), and their sum ``total``: what the run spends per 10 ms period
    on the machine."""
    if steps <= 0:
        return {name: None for name in (*cpu, 'total')}
    out: dict[str, float | None] = {name: 1e3 * c / steps for name, c in sorted(cpu.items())}
    out['total'] = 1e3 * sum(cpu.values()) / steps
    return out


def save_series(rows: dict[str, list[dict[str, float]]], path: Path) -> Path:
    """The collected time series as one .npz: arrays named ``<series>.<field>`` (truth, mpc, arm)."""
    arrays = {f'{key}.{name}': values for key, series in rows.items()
              for name, values in metrics.columns(series).items()}
    np.savez_compressed(path, **arrays)
    return path


def load_series(path: Path) -> dict[str, dict[str, np.ndarray]]:
    out: dict[str, dict[str, np.ndarray]] = {}
    with np.load(path) as data:
        for name in data.files:
            key, _, field_name = name.partition('.')
            out.setdefault(key, {})[field_name] = data[name]
    return out


def _summary(scenario: scn.Scenario, rows, wall, run_dir: Path, message: str, elapsed: float,
             restarts: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    cols = {k: metrics.columns(v) for k, v in rows.items()}
    if all(cols.get(k) for k in ('truth', 'mpc', 'arm')):
        out.update(metrics.summarize(cols['truth'], cols['mpc'], cols['arm'], wall_duration_s=wall))
        for key in ('lockstep_timeouts', 'commands_rejected', 'watchdog_holds', 'state_faults_injected'):
            if key in cols['truth']:
                out[key] = int(np.max(cols['truth'][key]))
        for key in ('command_wait_ms', 'plant_step_ms'):  # wall time per step, the plant's view
            if key in cols['truth']:
                values = cols['truth'][key]
                out[key] = metrics.percentiles_ms(values[np.isfinite(values)])
    else:
        missing = [k for k in ('truth', 'mpc', 'arm') if not cols.get(k)]
        out['error_metrics'] = f'no samples of {", ".join(SERIES_TOPICS[k] for k in missing)}'
    plant = scenario.parameters(interface.PLANT).get('plant', {})
    out.update({
        'scenario': scenario.path.name,
        'overrides': scenario.overrides,
        'seed': plant.get('noise', {}).get('seed', 0) if isinstance(plant, dict) else 0,
        'mode': scenario.run_params().mode,
        'samples': {k: len(v) for k, v in rows.items()},
        'wall_time_s': elapsed,
        'run_dir': str(run_dir),
        'restarts': restarts,
        'error': message or None,
    })
    return out


def progress_printer(stream=sys.stdout, tty: bool | None = None) -> Callable[..., None]:
    """A progress bar of sim time on a TTY (or ``tty=True``); otherwise one plain line per 10 % of the
    duration."""
    state = {'decile': -1}
    tty = stream.isatty() if tty is None else tty

    def show(t: float, duration: float, rtf: float | None, final: bool = False) -> None:
        frac = min(1.0, t / duration) if duration > 0 else 1.0
        rtf_s = f'  RTF {rtf:.2f}' if rtf else ''
        if tty:
            bar = '#' * int(30 * frac)
            stream.write(f'\r[{bar:<30}] {t:6.2f} / {duration:.2f} s{rtf_s}   ')
            if final:
                stream.write('\n')
            stream.flush()
        elif final or int(frac * 10) > state['decile']:
            state['decile'] = int(frac * 10)
            stream.write(f'sim time {t:.2f} / {duration:.2f} s{rtf_s}\n')
            stream.flush()
    return show
