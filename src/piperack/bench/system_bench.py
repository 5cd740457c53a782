"""System-level benchmark: whole Case 2 with every node as a process vs the same loop in one process.

- ``lockstep``: ``piperack run config/case2_inspection.yaml`` (lockstep, all nodes as processes, Fast
  DDS on localhost) and, in the same run, :func:`piperack.launch.inprocess.run_inprocess` of the same
  effective scenario (same plant settings, no ROS); real-time factors = sim time / wall time of the
  stepping loop (the launcher's summary.json, the in-process loop's own clock) and their ratio.
  The in-process run also gives the wall time per part (plant step, truth, MPC, arm controller).
- ``realtime``: the same scenario in realtime mode at 100 Hz; the plant counts deadline misses
  (summary.json).  The cycle latency state published -> command received is measured by an observer
  node in this process (own rclpy context, the run's ROS domain): per stamp t_k, the later arrival of
  /rover/wheel_torques and /arm/joint_torques of t_k minus the arrival of /joint_states of t_k, on
  this process' monotonic clock [ms]: an outside view, beside the plant's own
  (``command_wait_ms`` of summary.json: state published -> both commands in, per step).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from piperack import resources
from piperack.bench.timing import bench_main, machine
from piperack.launch.inprocess import run_inprocess
from piperack.runtime.dds import local_dds_environment

SCENARIO = 'case2_inspection.yaml'
DOMAIN_LOCKSTEP, DOMAIN_REALTIME = 91, 92


def scenario_path() -> Path:
    return resources.config_path(SCENARIO)


def run_processes(duration: float, mode: str, domain_id: int, workdir: Path, overrides: list[str] = ()
                  ) -> dict:
    """``piperack run`` of Case 2 as processes; returns its summary.json (and the launcher's wall time)."""
    run_dir = workdir / f'{mode}-{domain_id}'
    cmd = [sys.executable, '-m', 'piperack.cli.main', 'run', str(scenario_path()), '--run-dir', str(run_dir),
           '--quiet', '--domain-id', str(domain_id), '--mode', mode, '--duration', str(duration)]
    for o in overrides:
        cmd += ['--set', o]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          timeout=duration * 30 + 180)
    summary_file = run_dir / 'summary.json'
    if proc.returncode != 0 or not summary_file.exists():
        return {'error': f'piperack run exited {proc.returncode}: {proc.stdout[-800:]}'}
    summary = json.loads(summary_file.read_text())
    summary['launcher_wall_s'] = time.monotonic() - t0
    return summary


class LatencyObserver:
    """Arrival times of the state and both commands per stamp, in its own rclpy context and domain."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState

        from piperack.nodes import common
        os.environ.update(local_dds_environment())   # the run's own transport and discovery
        os.environ.pop('ROS_LOCALHOST_ONLY', None)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('bench_latency_observer', context=self.context)
        self.arrivals: dict[str, dict[int, float]] = {'state': {}, 'wheel': {}, 'arm': {}}
        for key, topic in (('state', '/joint_states'), ('wheel', '/rover/wheel_torques'),
                           ('arm', '/arm/joint_torques')):
            self.node.create_subscription(JointState, topic, self._callback(key), common.RELIABLE)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._running = True
        self._thread.start()

    def _callback(self, key: str):
        table = self.arrivals[key]
        clock = time.monotonic

        def on_message(msg) -> None:
            ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            table.setdefault(ns, clock())   # the first arrival: step 0 is re-sent until answered
        return on_message

    def _spin(self) -> None:
        while self._running and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()

    def latencies_ms(self) -> np.ndarray:
        """Per stamp with all three messages (step 0 excluded: the start handshake) [ms]."""
        s, w, a = self.arrivals['state'], self.arrivals['wheel'], self.arrivals['arm']
        stamps = sorted(set(s) & set(w) & set(a) - {0})
        return np.array([1e3 * (max(w[k], a[k]) - s[k]) for k in stamps])


def _percentiles(x: np.ndarray) -> dict:
    if x.size == 0:
        return {'median': None, 'p99': None, 'max': None, 'n': 0}
    return {'median': float(np.median(x)), 'p99': float(np.percentile(x, 99)), 'max': float(x.max()),
            'n': int(x.size)}


def lockstep(duration: float, workdir: Path) -> dict:
    procs = run_processes(duration, 'lockstep', DOMAIN_LOCKSTEP, workdir)
    inproc = run_inprocess(scenario_path(), duration=duration)
    rtf_p, rtf_i = procs.get('real_time_factor'), inproc.real_time_factor
    period = inproc.sim_s / max(1, len(inproc.part_s['plant_step']))
    parts = {k: {'median_ms': float(np.median(v) * 1e3), 'share_of_wall': float(v.sum() / inproc.wall_s)}
             for k, v in inproc.part_s.items()}
    same = ('theta_ss_error_rad', 'theta_max_abs_rad', 'ee_final_position_error_m', 'ee_tracking_rmse_m',
            'constraint_violations', 'fell', 'steps')
    return {'duration_s': duration, 'processes': {k: procs.get(k) for k in (
                'real_time_factor', 'wall_time_s', 'launcher_wall_s', 'lockstep_timeouts', 'steps',
                'mpc_solve_ms', 'controller_step_ms', 'command_wait_ms', 'plant_step_ms', 'error') + same},
            'inprocess': {'real_time_factor': rtf_i, 'wall_s': inproc.wall_s, 'parts': parts,
                          'mpc_solve_ms': inproc.summary['mpc_solve_ms'],
                          'mpc_iterations_median': float(np.median(inproc.series['mpc']['iterations'])),
                          'controller_step_ms': inproc.summary['controller_step_ms'],
                          'period_s': period, **{k: inproc.summary.get(k) for k in same}},
            'processes_over_inprocess': rtf_p / rtf_i if rtf_p else None}


def realtime(duration: float, workdir: Path) -> dict:
    observer = LatencyObserver(DOMAIN_REALTIME)
    try:
        procs = run_processes(duration, 'realtime', DOMAIN_REALTIME, workdir)
    finally:
        observer.close()
    lat = observer.latencies_ms()
    return {'duration_s': duration, 'rate_hz': 100.0, 'deadline_misses': procs.get('deadline_misses'),
            'steps': procs.get('steps'), 'error': procs.get('error'),
            'plant_command_wait_ms': procs.get('command_wait_ms'), 'plant_step_ms': procs.get('plant_step_ms'),
            'cycle_latency_ms': _percentiles(lat),
            'latency_over_2ms': int(np.count_nonzero(lat > 2.0)) if lat.size else None}


def run(quick: bool = False) -> dict:
    with tempfile.TemporaryDirectory(prefix='system_bench_') as tmp:
        out = {'benchmark': 'system', 'scenario': SCENARIO,
               'lockstep': lockstep(6.0 if quick else 42.0, Path(tmp)),
               'realtime': realtime(10.0 if quick else 60.0, Path(tmp))}
    out['machine'] = machine()
    return out


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'piperack bench system', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
