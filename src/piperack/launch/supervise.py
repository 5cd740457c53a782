"""Supervising a run of ``piperack run`` from the launcher's own ROS context.

The launcher's session (os.environ, SIGINT, rclpy; undone on every exit path), the checks before the
run starts (a free ROS domain, every edge of the topic contract connected) and the loop that follows
sim time until the plant reports the scenario finished, failing the run (RunFailed, the message names
the node and quotes its last log lines) when a node exits before the end or sim time stops advancing.
"""
from __future__ import annotations

import fcntl
import os
import signal
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, Mapping

import rclpy

from piperack import interface
from piperack.core.config import refusal_reason
from piperack.interface import RunParams
from piperack.launch.monitor import APPLIED_T
from piperack.launch.restart import RESTART_LIMIT, Restarter
from piperack.launch.supervisor import Supervisor, describe_exit
from piperack.nodes.common import EXIT_CONFIG_ERROR

DISCOVERY_S = 1.0  # wall time to discover a foreign run in the domain before starting
# The variables of the run's environment that rclpy reads at init in the launcher's own process.
LAUNCHER_ENV = ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOG_DIR', 'ROS_STATIC_PEERS',
                'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE', 'RMW_IMPLEMENTATION')


class RunFailed(RuntimeError):
    pass


@contextmanager
def launcher_session(env: Mapping[str, str]) -> Iterator[dict[str, bool]]:
    """The launcher's own ROS 2 context for one run, undone on every exit path.

    Inside, os.environ holds the run's domain and discovery settings (the LAUNCHER_ENV keys of ``env``:
    rclpy reads them at init) without ROS_LOCALHOST_ONLY, and a Ctrl-C sets the yielded
    ``{'flag': True}`` instead of raising, so the run can stop its nodes and still write its summary.
    On exit rclpy is shut down, and the SIGINT handler and os.environ are the caller's again.
    """
    saved = {key: os.environ.get(key) for key in (*LAUNCHER_ENV, 'ROS_LOCALHOST_ONLY')}
    interrupted = {'flag': False}

    def on_sigint(signum, frame):
        interrupted['flag'] = True

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        for key in LAUNCHER_ENV:
            if key in env:
                os.environ[key] = env[key]
        os.environ.pop('ROS_LOCALHOST_ONLY', None)
        rclpy.init(args=[], signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        try:
            yield interrupted
        finally:
            rclpy.try_shutdown()
    finally:
        # None: a handler not installed from Python, which cannot be put back; the default is closest.
        signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _failure(proc, sim_t: float | None, again: str = '') -> str:
    """Why node ``proc`` died: its one-line reason when it refused its configuration (exit status 2 and
    a refusal line in its log, piperack.nodes.common.spin_node; the stack stays in the log), otherwise
    the last lines of its log."""
    at = f' at sim time {sim_t:.2f} s' if sim_t is not None else ' before the simulation started'
    lines = proc.tail()
    reason = refusal_reason(lines) if proc.returncode == EXIT_CONFIG_ERROR else None
    if reason is not None:
        return f'node "{proc.name}" refused its configuration{again}{at}: {reason} (the stack: {proc.log_path})'
    tail = '\n'.join(f'    {line}' for line in lines) or '    (empty log)'
    return (f'node "{proc.name}" died ({describe_exit(proc.returncode)}){again}{at}; last lines of '
            f'{proc.log_path}:\n{tail}')


def wait_connected(monitor, supervisor, running, timeout, interrupted, say) -> None:
    t0 = time.monotonic()
    missing = interface.expected_edges(running)
    while time.monotonic() - t0 < timeout:
        check_alive(supervisor, monitor)
        if interrupted['flag']:
            raise KeyboardInterrupt
        missing = monitor.missing_edges(running)
        if not missing:
            say(f'graph connected in {time.monotonic() - t0:.1f} s '
                f'({len(interface.expected_edges(running | {interface.LAUNCHER}))} topic edges)')
            return
        time.sleep(0.1)
    shown = '; '.join(f'{t}: {p} -> {s}' for t, p, s in missing[:6])
    # which step of discovery failed: a node absent from the graph was never discovered at all (its
    # participant), one present lacks endpoints or their matching
    absent = sorted(running - set(monitor.get_node_names()))
    where = (f'not in the graph at all: {", ".join(absent)}' if absent
             else 'every node is in the graph, some of their endpoints not discovered or not matched')
    raise RunFailed(f'the graph did not connect within {timeout:.0f} s; missing: {shown}; {where}')


@contextmanager
def domain_claim(domain: int, lock_dir: Path | None = None) -> Iterator[Path]:
    """This host's claim on a ROS domain for one run: an exclusive lock on one file per domain (in the
    temporary directory), held while the run lasts and released by the kernel however the launcher
    ends.  A second launcher on the host is refused at once (RunFailed), whatever the DDS discovery
    timing: under load, discovery of a running graph can take longer than check_domain_free's wait,
    and the second run's plant then disturbed the first one.  Other participants in the domain (not
    piperack launchers) are still found by check_domain_free."""
    path = (lock_dir or Path(tempfile.gettempdir())) / f'piperack-ros-domain-{domain}.lock'
    with open(path, 'a+') as claim:
        try:
            fcntl.flock(claim, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunFailed(f'ROS_DOMAIN_ID={domain} is in use by another run (found a piperack launcher '
                            f'holding {path}); choose another with --domain-id') from None
        try:
            claim.truncate(0)
            claim.write(f'{os.getpid()}\n')
            claim.flush()
            yield path
        finally:
            fcntl.flock(claim, fcntl.LOCK_UN)


def check_domain_free(monitor, domain: int) -> None:
    """Refuse a ROS domain another run is using (its nodes would answer ours)."""
    time.sleep(DISCOVERY_S)
    names = monitor.get_node_names()
    launchers = {interface.LAUNCHER} if names.count(interface.LAUNCHER) > 1 else set()
    foreign = sorted({n for n in names if n in interface.NODE_MODULES} | launchers)
    if foreign:
        raise RunFailed(f'ROS_DOMAIN_ID={domain} is in use by another run (found {", ".join(foreign)}); '
                        f'choose another with --domain-id')


def check_alive(supervisor, monitor, restarter: Restarter | None = None) -> None:
    """RunFailed when a node has died, unless ``restarter`` (sim time running) starts it again."""
    if monitor.count_publishers(interface.CLOCK) > 1:
        # The same refusal as check_domain_free's, found later when discovery was slower than its wait.
        raise RunFailed(f'ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "?")} is in use by another run (found '
                        f'a second plant publishing {monitor.resolve_topic_name(interface.CLOCK)}); choose another '
                        'with --domain-id')
    sim = monitor.sim_ns / 1e9 if monitor.sim_ns is not None else None
    for proc in supervisor.dead():
        if restarter is None or sim is None or not restarter.restart(proc, sim):
            again = restarter is not None and sim is not None and proc.name in restarter.nodes
            raise RunFailed(_failure(proc, sim, f' again after {RESTART_LIMIT} restarts' if again else ''))


def print_events(monitor, say) -> None:
    """Every WARN and ERROR on /diagnostics since the last call, and every parameter change applied."""
    for ev in monitor.take_events():
        if ev.level != 'OK' or APPLIED_T in ev.values:
            say(f'[{ev.node}] {ev.level}: {ev.message}')


def follow(monitor, supervisor, params: RunParams, options, interrupted, say, restarter,
            on_stepping: Callable[[], object]) -> None:
    """Until the plant says the scenario finished; ``on_stepping()`` once sim time runs.  Sim time that
    stops advancing fails the run; at 0 s it waits ``startup_timeout_s`` longer: there the plant waits for
    the controllers' first commands up to that bound (their first step builds what they hold, seconds of
    CPU on a loaded machine) and fails itself after it."""
    stall_limit = 3.0 * params.lockstep_timeout_s + 10.0
    last_ns, last_change = None, time.monotonic()
    while monitor.finished is None:
        if monitor.sim_ns is not None:
            on_stepping()
        check_alive(supervisor, monitor, restarter)
        if interrupted['flag']:
            raise KeyboardInterrupt
        print_events(monitor, say)
        now = time.monotonic()
        sim_ns = monitor.sim_ns
        if sim_ns != last_ns:
            last_ns, last_change = sim_ns, now
        elif sim_ns is not None and now - last_change > stall_limit + (params.startup_timeout_s if sim_ns == 0 else 0):
            raise RunFailed(f'sim time stalled at {sim_ns / 1e9:.2f} s for {now - last_change:.0f} s of wall time')
        if options.progress is not None and sim_ns is not None:
            wall = (monitor.last_clock_wall or now) - (monitor.first_clock_wall or now)
            options.progress(sim_ns / 1e9, params.duration, sim_ns / 1e9 / wall if wall > 0 else None)
        time.sleep(0.1)
    if options.progress is not None and monitor.sim_ns is not None:  # the bar's last state, and its newline
        wall = (monitor.last_clock_wall or 0.0) - (monitor.first_clock_wall or 0.0)
        options.progress(monitor.sim_ns / 1e9, params.duration, monitor.sim_ns / 1e9 / wall if wall > 0 else None,
                         True)
    print_events(monitor, say)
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
