"""One run of a scenario: validate, start every node as its own process, supervise, summarise.

Sequence: prepare the effective scenario (piperack.launch.prepare: ConfigError before anything starts)
-> write the run's world, RUN_DIR/world (the scenario's description and its URDFs), and the effective
scenario naming it to RUN_DIR/scenario.yaml (every node reads it with --params-file) -> plan and build
the whole-arm reference (piperack.launch.feasibility: an infeasible case is a ConfigError, the reference
is cached for the arm controller) -> start the launcher's
monitor node and the node processes in an isolated ROS domain -> wait until every edge of the topic
contract is connected -> follow the sim clock until the plant reports the scenario finished
(piperack.launch.supervise) -> stop every node -> RUN_DIR/summary.json from piperack.metrics.summarize.

The run fails (RunFailed, the message names the node and quotes its last log lines) when a node exits
before the end, the graph does not connect within ``startup_timeout_s``, or sim time stops advancing;
a node named with ``--restart`` is started again instead (piperack.launch.restart).
"""
from __future__ import annotations

import os
import sys
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from piperack import interface, metrics
from piperack.bridge.config import BridgeConfig
from piperack.core.config import ConfigError, build
from piperack.deploy.spec import dds_environment
from piperack.launch import realtime, report
from piperack.launch import scenario as scn
from piperack.launch.feasibility import check_feasible, write_run_world
from piperack.launch.monitor import SERIES_TOPICS, DiagnosticEvent, Monitor
from piperack.launch.prepare import RunOptions, default_domain, default_run_dir, prepare, resolve_deployment
from piperack.launch.restart import Restarter, check_restart
from piperack.launch.supervise import (
    RunFailed,
    check_domain_free,
    cpu_seconds,
    domain_claim,
    follow,
    launcher_session,
    print_events,
    wait_connected,
)
from piperack.launch.supervisor import StartGate, Supervisor, isolated_env, write_nodes
from piperack.numerics import kernels_in_use

REFUSED_EXIT_S = 15.0   # for the nodes of a refused run to finish their imports and leave, before SIGINT
FLIGHT_S = 0.2          # after the nodes stopped: their last samples reach the monitor (4 reception batches)
EXIT_OK = 0
EXIT_FAILED = 1
EXIT_CONFIG = 2
EXIT_INTERRUPTED = 130
SERIES_FILE = 'series.npz'


@dataclass
class RunResult:
    run_dir: Path
    summary: dict[str, Any]
    exit_code: int
    message: str = ''


def run(options: RunOptions) -> RunResult:
    """Run the scenario; raises ConfigError for a bad scenario/override, otherwise returns a result."""
    scenario = prepare(options)
    restartable = check_restart(tuple(options.restart), scenario.nodes)
    try:
        namespace = interface.check_namespace(options.namespace)
    except ValueError as exc:
        raise ConfigError(f'--namespace: {exc}') from None
    params = scenario.run_params()
    forwards = bridge_forwards(scenario)
    run_dir = (options.run_dir or default_run_dir(options.scenario)).resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    deployment = resolve_deployment(options, scenario.nodes)
    local_nodes = [n for n in scenario.nodes if deployment is None or deployment.host_of(n) == options.host]
    world = write_run_world(scenario, run_dir)
    params_file = scenario.write(run_dir / 'scenario.yaml', namespace)
    check_feasible(scenario, params_file, world)   # an infeasible case: ConfigError before any node starts
    if deployment is not None:
        domain = deployment.domain_id
        env = {**isolated_env(domain, run_dir), **dds_environment(deployment, options.host, run_dir)}
    else:
        domain = options.domain_id if options.domain_id is not None else default_domain()
        env = isolated_env(domain, run_dir)
    supervisor = Supervisor(run_dir, env, namespace)
    say = options.say
    restarter = Restarter(supervisor, params_file, restartable, say)
    message, code = '', EXIT_OK
    realtime.preflight(params, say)
    launcher_grant: dict[str, str] = {}
    with launcher_session(env) as interrupted, ExitStack() as claims:
        monitor = Monitor(namespace, forwards)
        monitor.start()
        wall0 = time.monotonic()
        cpu_start = time.process_time()
        cpu_marks: dict[str, dict[str, float]] = {}   # 'stepping': CPU when sim time started (see follow)
        gate = StartGate()
        try:
            if deployment is None:  # a deployment's domain holds the other hosts' nodes by design
                claims.enter_context(domain_claim(domain))
            for node in local_nodes:
                supervisor.start(node, interface.NODE_MODULES[node], params_file, gate)
            if deployment is None:
                check_domain_free(monitor, domain)   # while the nodes import, before they join the domain
            gate.open()
            write_nodes(supervisor, run_dir)
            launcher_grant = claims.enter_context(realtime.launcher_priority(params))
            where = f', host {options.host} of {options.deployment}' if deployment is not None else ''
            under = f', namespace {namespace}' if namespace else ''
            say(f'run dir {run_dir}  (ROS_DOMAIN_ID={domain}{where}{under}, nodes: {", ".join(local_nodes)})')
            wait_connected(monitor, supervisor, set(scenario.nodes), params.startup_timeout_s, interrupted, say)
            if interface.PLANT in local_nodes:  # only the plant's own launcher starts the run: it must see step 0
                monitor.start_run()
            follow(monitor, supervisor, params, options, interrupted, say, restarter,
                    lambda: cpu_marks.setdefault('stepping', cpu_seconds(supervisor, cpu_start)))
        except RunFailed as exc:
            message, code = str(exc), EXIT_FAILED
        except KeyboardInterrupt:
            message, code = 'interrupted (Ctrl-C)', EXIT_INTERRUPTED
        finally:
            try:
                if interrupted['flag'] and code == EXIT_OK:
                    message, code = 'interrupted (Ctrl-C)', EXIT_INTERRUPTED
                cpu_end = cpu_seconds(supervisor, cpu_start)   # while the nodes' /proc entries exist
            finally:  # whatever failed above, no node process outlives its launcher
                gate.close()
                if not gate.opened:   # refused: each node leaves by itself once imported (no traceback)
                    supervisor.wait_exited(REFUSED_EXIT_S)
                supervisor.stop_all()
            # The record is read once the nodes have stopped: read while they still ran (a run cut by a
            # node's death or Ctrl-C), each series would end wherever its samples in flight happened to
            # be, the answers trailing the truth by more than the command delay now and then.
            try:
                time.sleep(FLIGHT_S)
                wall = monitor.last_clock_wall - monitor.first_clock_wall if monitor.first_clock_wall else None
                rows = monitor.snapshot_rows()
                granted = realtime.grants(monitor.status_values(), launcher_grant)
                changes = sorted(monitor.parameter_changes, key=lambda c: (c['t'], c['node'], c['name']))
                print_events(monitor, say)
            finally:
                monitor.stop()
    summary = _summary(scenario, rows, wall, run_dir, message, time.monotonic() - wall0, restarter.events)
    if granted:
        summary['scheduling'] = granted
    summary['parameter_changes'] = changes
    stepping = cpu_marks.get('stepping', {})
    truth = rows.get('truth') or []
    summary['cpu_ms_per_step'] = cpu_ms_per_step(
        {name: c - stepping.get(name, 0.0) for name, c in cpu_end.items()}, len(truth) - 1)
    # Judged by the plant's own launcher (another host's of a deployment may record no series at all).
    gap = truth_record_gap(len(truth), monitor.finished) if interface.PLANT in local_nodes else None
    if gap is not None:
        summary['record_incomplete'] = gap
        say(record_incomplete_line(gap))
    verdict = realtime_verdict(summary, truth[-1]['t'] - truth[0]['t'] if len(truth) > 1 else 0.0)
    if verdict:
        summary['realtime_verdict'] = verdict
        say(verdict)
    save_series(rows, run_dir / SERIES_FILE)
    report.write(summary, run_dir / 'summary.json')
    return RunResult(run_dir, summary, code, message)


def bridge_forwards(scenario: scn.Scenario) -> Callable[[str], bool] | None:
    """Whether the run's Zenoh bridge forwards a topic (full ROS name), from its allow/deny lists; None
    without a bridge.  Raises ConfigError for a malformed bridge block (before any process starts)."""
    if interface.BRIDGE not in scenario.nodes:
        return None
    block = scenario.blocks.get(interface.BRIDGE, {}).get('bridge', {})
    bridge = build(BridgeConfig, block, f'{interface.BRIDGE}.bridge')
    writes = {topic for topic, _ in bridge.writes_topics}
    selection = bridge.topic_filter
    return lambda name: name not in writes and selection.selects(name)


# Share of missed periods, or of sim time lost behind wall time, above which a realtime run did not keep
# real time (its results are not those of the control law at its rate: the plant held commands or waited).
REALTIME_MISS_LIMIT = 0.005


def truth_record_gap(received: int, finished: DiagnosticEvent | None) -> dict[str, int] | None:
    """``record_incomplete`` of summary.json: how many /plant/truth samples the launcher's record holds
    (``received``) of those the plant published (one per state, steps 0..N: N + 1, N from its ``finished``
    report), and the plant's own count of deadline misses; None when the record is whole or the plant did
    not report its steps (a run cut short).  Only /plant/truth: the controllers may skip a late state in
    real time, so fewer status rows than states is no loss."""
    values = finished.values if finished is not None else {}
    try:
        published = int(values['steps']) + 1
        misses = int(values.get('deadline_misses', 0))
    except (KeyError, ValueError):
        return None
    if received >= published:
        return None
    return {'received': received, 'published': published, 'plant_deadline_misses': misses}


def record_incomplete_line(gap: dict[str, int]) -> str:
    """The loud line of a run whose launcher lost /plant/truth samples: its metrics cover the rest only."""
    return (f'RECORD INCOMPLETE: the launcher received {gap["received"]} of the {gap["published"]} '
            f'/plant/truth samples the plant published (its reception starved and the series history overflowed); '
            f'the metrics of the summary cover those received only. The plant counted {gap["plant_deadline_misses"]} '
            f'deadline misses in {gap["published"] - 1} steps.')


def realtime_verdict(summary: dict[str, Any], sim_duration_s: float) -> str | None:
    """The loud line of a realtime run that missed more than REALTIME_MISS_LIMIT of its deadlines, or
    whose sim time fell behind wall time by more than that share of its ``sim_duration_s`` (a few long
    overruns: docs/SYSTEM.md, "Overruns").  Where the launcher's record lost states
    (``record_incomplete``), the plant's own counts."""
    gap = summary.get('record_incomplete')
    if gap:
        misses, steps = gap['plant_deadline_misses'], gap['published']
    else:
        misses, steps = summary.get('deadline_misses') or 0, summary.get('steps')
    slip = summary.get('schedule_slip_s') or 0.0
    if summary.get('mode') != 'realtime' or not steps or (
            misses <= REALTIME_MISS_LIMIT * steps and slip <= REALTIME_MISS_LIMIT * sim_duration_s):
        return None
    return (f'REAL TIME NOT KEPT: {misses} of {steps} periods ({100 * misses / steps:.1f} %) missed their '
            f'deadline, sim time fell {slip:.2f} s behind wall time (limits {100 * REALTIME_MISS_LIMIT:g} %); '
            f'CPU per period: '
            f'{summary.get("cpu_ms_per_step", {}).get("total", float("nan")):.1f} ms of the machine\'s '
            f'{10.0 * os.cpu_count():.0f} ms. The numbers of the summary are not the control law at its rate.')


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
        if scenario.run_params().mode == 'realtime' and 'schedule_slip_ms' in cols['truth']:
            # Wall time the realtime schedule moved on by after late periods (sim time behind wall time).
            out['schedule_slip_s'] = 1e-3 * float(np.max(cols['truth']['schedule_slip_ms']))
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
        'numeric_kernels': kernels_in_use(os.environ),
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
