"""Bridge and network: a Zenoh client sending garbage to the bridge's keys (the ROS topics' names,
through the router), clients without (or with wrong) credentials, and the Zenoh router killed and
restarted, all during one lockstep Case-1 run whose bridge is a client of that router.  The router
requires user/password (config/zenoh/router_usrpwd.json5, docs/ZENOH.md); the bridge and the garbage
client present the example's credentials, the unauthorised clients are refused.  The ROS side never
stalls and nothing gets into the ROS graph (zenoh_to_ros is empty by default): the run's series (the
plant's truth and the MPC's commands) equal an undisturbed run's bit for bit, every step of it (the
reference: the same chain of core calls in one process, piperack.launch.inprocess, bit-identical to
a lockstep run: tests/system/test_determinism.py)."""
from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from piperack.bridge.session import open_session, session_config
from piperack.launch.inprocess import run_inprocess

from bridge_helpers import Processes, client_session, free_port, start_router
from fault_helpers import LiveRun
from system_helpers import ROOT, scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]
GARBAGE_KEYS = ('rover/wheel_torques', 'arm/joint_torques', 'mpc/stabilizing_force', 'clock', 'plant/truth',
                'launcher/start', 'diagnostics', 'joint_states')
GARBAGE = (b'', b'\xff\x00garbage', bytes(range(256)) * 4, b'{"effort": [1e9, 1e9]}')
PHYSICAL = ('t', 'theta', 'theta_dot', 'tau_w1_applied', 'tau_w2_applied', 'ee_x', 'ee_y', 'ee_z')
COMMANDS = ('t', 'u_fp', 'u_tau1', 'u_tau2')   # the MPC's u, step for step
ROUTER_CONFIG = 'config/zenoh/router_usrpwd.json5'   # its dictionary file is relative to the repository
CLIENT_CONFIG = str(ROOT / 'config' / 'zenoh' / 'client_usrpwd.json5')
# The run outlasts the wall-time sequence below (sprays, refused sessions, router down 0.5 s and back)
# however fast it goes: the test stops it (Ctrl-C) once the sequence is over.  A 5 s run once ended
# first on an idle machine.
DURATION_S = 40.0
CASE1 = scenario('case1_stabilization.yaml')


def _spray(endpoint: str, seconds: float) -> int:
    """Garbage on every key for ``seconds`` (wall); the number of puts."""
    session = client_session(endpoint, config_file=CLIENT_CONFIG)
    n, end = 0, time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            for key in GARBAGE_KEYS:
                session.put(key, GARBAGE[n % len(GARBAGE)])
                n += 1
            time.sleep(0.02)
    finally:
        session.close()
    return n


def _refused(endpoint: str, tmp_path) -> list[bool]:
    """Sessions with no credentials and with a wrong password: True for each one the router refused."""
    wrong = tmp_path / 'wrong.json5'
    wrong.write_text('{transport: {auth: {usrpwd: {user: "monitor", password: "guess"}}}}')
    refused = []
    for config_file in ('', str(wrong)):
        try:
            open_session(session_config('client', (), (endpoint,), config_file=config_file,
                                        connect_timeout=1.0)).close()
            refused.append(False)
        except ValueError:
            refused.append(True)
    return refused


def test_garbage_and_router_restart_leave_the_ros_side_alone(tmp_path, reliability):
    processes = Processes(tmp_path)
    endpoint = f'tcp/127.0.0.1:{free_port()}'
    try:
        router = start_router(processes, endpoint, 'router1', config=ROUTER_CONFIG, env=dict(os.environ))
        live = LiveRun.start(CASE1, tmp_path / 'run', 3, '--duration', str(DURATION_S),
                             '--bridge',
                             '--set', 'zenoh_bridge_node.bridge.mode=client',
                             '--set', f'zenoh_bridge_node.bridge.connect=[{endpoint}]',
                             '--set', 'zenoh_bridge_node.bridge.listen=[]',
                             '--set', f'zenoh_bridge_node.bridge.zenoh_config={CLIENT_CONFIG}')
        live.wait_sim_time(0.2)
        puts = _spray(endpoint, 1.0)
        refused = _refused(endpoint, tmp_path)
        os.kill(router.pid, signal.SIGKILL)
        router.wait()
        down_at = live.wait_sim_time(0.8)
        time.sleep(0.5)
        start_router(processes, endpoint, 'router2', config=ROUTER_CONFIG, env=dict(os.environ))
        puts += _spray(endpoint, 1.0)
        during = live.proc.poll() is None  # the whole fault happened while the run was going
        live.proc.send_signal(signal.SIGINT)
        run = live.finish()
    finally:
        processes.close()
    s = run.summary
    truth = run.series['truth']
    n = len(truth['t'])
    # Stopped by SIGINT, the launcher may hold the MPC's answer to a state whose truth sample it did not
    # collect: the undisturbed run covers both series.
    end = max([truth['t'][-1], *run.series['mpc']['t'][-1:]])   # no answers at all: 0 < m below says so
    undisturbed = run_inprocess(CASE1, duration=float(end)).series
    clean = undisturbed['truth']
    mpc, clean_mpc = run.series['mpc'], undisturbed['mpc']
    m = len(mpc['t'])   # the MPC's answers the launcher collected when the test stopped the run
    identical = (len(clean['t']) >= n and all(np.array_equal(truth[k], clean[k][:n]) for k in PHYSICAL)
                 and 0 < m <= len(clean_mpc['t'])
                 and all(np.array_equal(mpc[k], clean_mpc[k][:m]) for k in COMMANDS))
    stalls = s['lockstep_timeouts'] + s['watchdog_holds']
    # Stopped by the test: exit 130 and the summary says so; a dead bridge would have ended it first (1).
    stopped = run.returncode == 130 and s['error'] == 'interrupted (Ctrl-C)'
    ok = during and stopped and identical and stalls == 0 and s['commands_rejected'] == 0
    reliability('bridge / network', 'Zenoh clients without credentials and with a wrong password, during the '
                '--bridge run (router with user/password access control)',
                'unauthorised access refused; the ROS side never stalls',
                f'refused: no credentials {refused[0]}, wrong password {refused[1]}; the bridge (authorised) ran until '
                f'the test stopped the run: {stopped}; all {n} steps and {m} MPC commands bit-identical to the '
                f'undisturbed run: {identical}',
                '0 periods (no degradation)', 'none on the ROS side', ok and all(refused))
    reliability('bridge / network', f'{puts} garbage puts on the ROS topics\' Zenoh keys, and the Zenoh router '
                f'killed (by sim {down_at:.1f} s) and restarted 0.5 s later, during a --bridge run (bridge a client '
                'of the router)',
                'the ROS side never stalls; nothing injected into the ROS graph',
                f'all during the run: {during}; exit {run.returncode} (stopped by the test, bridge alive); '
                f'all {n} steps and {m} MPC commands bit-identical to the undisturbed run: '
                f'{identical}; lockstep timeouts + watchdog holds: {stalls}; commands rejected by the plant: '
                f'{s["commands_rejected"]}', '0 periods (no degradation)', 'none on the ROS side', ok)
    assert ok and all(refused), (during, run.returncode, s['error'], identical, stalls, s['commands_rejected'], refused)
