"""A deterministic synthetic run following the topic contract (docs/INTERFACES.md), without physics.

It stands in for the real system where the recorder, the analysis and the replay are tested on their
own: every contract topic, its type, its labelled fields and its rate, with Case-2-shaped signals
(theta recovering from -0.1745 rad, the probe travelling to pipe 2, force ramps to 3, 6 and 9 N).
The numbers are illustrative, not results.  :func:`synthetic_run` returns the messages in publication
order together with the in-memory series, so a test can compare metrics of the two.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from piperack import labels
from piperack.bag.recorder import TYPESTORE
from piperack.core.model import WHEEL_JOINTS

T = TYPESTORE.types
TRUTH_FIELDS = ('t', 'theta', 'theta_dot', 'roll', 'wheel_1_normal_N', 'wheel_2_normal_N',
                'wheel_1_slip_mps', 'wheel_2_slip_mps', 'wheel_1_contact', 'wheel_2_contact',
                'tau_w1_applied', 'tau_w2_applied', 'probe_force_z_N', 'probe_contact', 'ee_x', 'ee_y',
                'ee_z', 'min_obstacle_distance_m', 'min_self_distance_m', 'unplanned_contacts', 'fell')
MPC_FIELDS = ('t', 'theta', 'theta_dot', 'u_fp', 'u_tau1', 'u_tau2', 'F_n1', 'F_n2', 'F_n3', 'F_n4',
              'tau1_bound', 'tau2_bound', 'solve_ms', 'status', 'slack_max')
ARM_FIELDS = ('t', 'lambda', 'f_des_N', 'f_meas_N', 'ee_pos_err_m', 'ee_rot_err_rad', 'ee_x_des',
              'ee_y_des', 'ee_z_des', 'cond_J', 'damping', 'min_obstacle_distance_m',
              'min_self_distance_m', 'step_ms', 'saturated')
ARM_JOINTS = tuple(f'arm_joint_{i}' for i in range(1, 22))
REST = np.array([1.617292, 0, -1.048558, -0.685437, -0.685600, -0.187654, 0.145120, 0.819120, 0.684239,
                 0.673976, 0.611773, 0.476894, 0.103673, 0.145142, -0.093410, 0.414690, 0.041469,
                 0.031206, -0.031206, 0.146241, 0.0])


@dataclass(frozen=True)
class SyntheticRun:
    """``messages``: (receive time [ns], topic, type, message) in publication order;
    ``series``: topic -> field -> array, exactly the values of the labelled messages."""

    messages: list[tuple[int, str, str, object]]
    series: dict[str, dict[str, np.ndarray]]
    rates_hz: dict[str, float]


def _stamp(t_ns: int):
    return T['builtin_interfaces/msg/Time'](sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def _header(t_ns: int, frame: str):
    return T['std_msgs/msg/Header'](stamp=_stamp(t_ns), frame_id=frame)


def labelled(values: dict[str, float]):
    msg = T['std_msgs/msg/Float64MultiArray'](layout=T['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0),
                                               data=np.zeros(0))
    labels.fill_multiarray(msg, values, lambda: T['std_msgs/msg/MultiArrayDimension'](label='', size=0, stride=0))
    msg.data = np.array(msg.data, dtype=np.float64)
    return msg


def _force_reference(t: np.ndarray, start: float, levels_N=(3.0, 6.0, 9.0)) -> np.ndarray:
    """Linear ramps 0 -> levels_N[0] -> levels_N[1] ... [N], 0.5 s each, with 1.5 s plateaus."""
    f = np.zeros_like(t)
    lo = 0.0
    for k, level in enumerate(levels_N):
        t0 = start + 2.0 * k
        f = np.where(t >= t0, np.clip(lo + (level - lo) * (t - t0) / 0.5, min(lo, level), max(lo, level)), f)
        lo = level
    return f


DEFAULT_WAYPOINTS_YZ = ((-1.46, 2.55), (-1.51, 2.37), (-1.525, 1.825), (-1.71, 1.7808), (-1.71, 1.8808))


def _along(waypoints: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points at fractions ``s`` of the polyline's arc length."""
    length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
    d = s * length[-1]
    return np.stack([np.interp(d, length, waypoints[:, 0]), np.interp(d, length, waypoints[:, 1])], axis=1)


def synthetic_run(duration_s: float = 8.0, seed: int = 7, rate_hz: float = 100.0, slow_every: int = 10,
                  waypoints_yz=DEFAULT_WAYPOINTS_YZ, force_levels_N=(3.0, 6.0, 9.0)) -> SyntheticRun:
    """Deterministic Case-2-shaped run; the probe follows ``waypoints_yz`` (the plan's, in W) in 1.8 s
    and presses with the plateaus ``force_levels_N`` [N] from t = 2 s, one every 2 s; /joint_states,
    /rover/odom and the command topics at ``rate_hz / slow_every``."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * rate_hz))
    ts = 1.0 / rate_hz
    t = np.arange(n) * ts
    theta = -0.1745 * np.exp(-4.0 * t) * np.cos(3.0 * t) + 0.004 * rng.standard_normal(n)
    theta_dot = np.gradient(theta, ts)
    tau = np.clip(-12.0 * theta - 1.5 * theta_dot, -1.0, 1.0)
    waypoints = np.asarray(waypoints_yz, dtype=float)
    s = np.clip(t / 1.8, 0.0, 1.0)
    ee_des = _along(waypoints, 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)
    ee = ee_des + 0.002 * np.exp(-t)[:, None] * rng.standard_normal((n, 2))
    f_des = _force_reference(t, 2.0, force_levels_N)
    f_meas = np.zeros(n)
    for k in range(1, n):
        f_meas[k] = f_meas[k - 1] + ts / 0.08 * (f_des[k] - f_meas[k - 1])
    f_meas += 0.05 * rng.standard_normal(n) * (f_des > 0)
    lam = (t >= 1.9).astype(float)
    obstacle = 0.03 + 0.1 * np.abs(np.cos(1.3 * t))
    truth = {
        't': t, 'theta': theta, 'theta_dot': theta_dot, 'roll': theta + 0.02,
        'wheel_1_normal_N': 40 + 5 * theta, 'wheel_2_normal_N': 40 - 5 * theta,
        'wheel_1_slip_mps': 1e-5 * rng.standard_normal(n), 'wheel_2_slip_mps': 1e-5 * rng.standard_normal(n),
        'wheel_1_contact': np.ones(n), 'wheel_2_contact': np.ones(n),
        'tau_w1_applied': tau, 'tau_w2_applied': tau, 'probe_force_z_N': f_meas,
        'probe_contact': (f_meas > 0.1).astype(float), 'ee_x': np.full(n, 0.3), 'ee_y': ee[:, 0],
        'ee_z': ee[:, 1], 'min_obstacle_distance_m': obstacle, 'min_self_distance_m': 0.05 + 0.0 * t,
        'unplanned_contacts': np.zeros(n), 'fell': np.zeros(n)}
    mpc = {
        't': t, 'theta': theta, 'theta_dot': theta_dot, 'u_fp': np.clip(40 * np.abs(theta), 0, 10),
        'u_tau1': tau, 'u_tau2': tau, 'F_n1': 30 + 10 * theta, 'F_n2': -5 + theta, 'F_n3': -4 + theta,
        'F_n4': -3 + theta, 'tau1_bound': np.ones(n), 'tau2_bound': np.ones(n),
        'solve_ms': 1.5 + 0.2 * rng.random(n), 'status': np.zeros(n), 'slack_max': np.zeros(n)}
    err = np.linalg.norm(ee - ee_des, axis=1)
    arm = {
        't': t, 'lambda': lam, 'f_des_N': f_des, 'f_meas_N': f_meas, 'ee_pos_err_m': err,
        'ee_rot_err_rad': 0.5 * err, 'ee_x_des': np.full(n, 0.3), 'ee_y_des': ee_des[:, 0],
        'ee_z_des': ee_des[:, 1], 'cond_J': 20 + t, 'damping': np.full(n, 1e-3),
        'min_obstacle_distance_m': obstacle, 'min_self_distance_m': 0.05 + 0.0 * t,
        'step_ms': 0.8 + 0.1 * rng.random(n), 'saturated': np.zeros(n)}
    series = {'/plant/truth': truth, '/mpc/status': mpc, '/arm/status': arm}
    messages: list[tuple[int, str, str, object]] = []
    path = T['nav_msgs/msg/Path'](header=_header(0, 'world'), poses=[
        T['geometry_msgs/msg/PoseStamped'](header=_header(0, 'world'), pose=T['geometry_msgs/msg/Pose'](
            position=T['geometry_msgs/msg/Point'](x=0.3, y=float(p[0]), z=float(p[1])),
            orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)))
        for p in waypoints])
    messages.append((0, '/planner/path', 'nav_msgs/msg/Path', path))
    for k in range(n):
        t_ns = int(round(t[k] * 1e9))
        messages.append((t_ns, '/clock', 'rosgraph_msgs/msg/Clock', T['rosgraph_msgs/msg/Clock'](clock=_stamp(t_ns))))
        for topic, cols, fields in (('/plant/truth', truth, TRUTH_FIELDS), ('/mpc/status', mpc, MPC_FIELDS),
                                    ('/arm/status', arm, ARM_FIELDS)):
            messages.append((t_ns, topic, 'std_msgs/msg/Float64MultiArray',
                             labelled({f: float(cols[f][k]) for f in fields})))
        if k % slow_every == 0:
            q = REST + (np.pi / 2 * min(1.0, t[k] / 1.8)) * (np.arange(21) == 1)
            names = list(ARM_JOINTS + WHEEL_JOINTS)
            pos = np.concatenate([q, np.zeros(4)])
            messages.append((t_ns, '/joint_states', 'sensor_msgs/msg/JointState', T['sensor_msgs/msg/JointState'](
                header=_header(t_ns, 'rover_body'), name=names, position=pos, velocity=np.zeros(25),
                effort=np.zeros(25))))
            roll = float(truth['roll'][k])
            h = 0.2611
            pose = T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=0.0, y=-1.23 - h * math.sin(roll),
                                                      z=2.0276 + h * math.cos(roll)),
                orientation=T['geometry_msgs/msg/Quaternion'](x=math.sin(roll / 2), y=0.0, z=0.0, w=math.cos(roll / 2)))
            cov = np.zeros(36)
            messages.append((t_ns, '/rover/odom', 'nav_msgs/msg/Odometry', T['nav_msgs/msg/Odometry'](
                header=_header(t_ns, 'world'), child_frame_id='rover_body',
                pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=cov),
                twist=T['geometry_msgs/msg/TwistWithCovariance'](twist=T['geometry_msgs/msg/Twist'](
                    linear=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0),
                    angular=T['geometry_msgs/msg/Vector3'](x=float(theta_dot[k]), y=0.0, z=0.0)), covariance=cov))))
            vec = T['geometry_msgs/msg/Vector3']
            wrench = T['geometry_msgs/msg/Wrench'](force=vec(x=0.0, y=0.0, z=float(f_meas[k])),
                                                    torque=vec(x=0.0, y=0.0, z=0.0))
            messages.append((t_ns, '/probe/wrench', 'geometry_msgs/msg/WrenchStamped',
                             T['geometry_msgs/msg/WrenchStamped'](header=_header(t_ns, 'probe_tip'), wrench=wrench)))
            fp = T['geometry_msgs/msg/Wrench'](force=vec(x=0.0, y=0.0, z=float(mpc['u_fp'][k])),
                                               torque=vec(x=0.0, y=0.0, z=0.0))
            messages.append((t_ns, '/mpc/stabilizing_force', 'geometry_msgs/msg/WrenchStamped',
                             T['geometry_msgs/msg/WrenchStamped'](header=_header(t_ns, 'world'), wrench=fp)))
            messages.append((t_ns, '/rover/wheel_torques', 'sensor_msgs/msg/JointState',
                             T['sensor_msgs/msg/JointState'](
                header=_header(t_ns, 'rover_body'), name=['wheel_1', 'wheel_2'], position=np.zeros(0),
                velocity=np.zeros(0), effort=np.array([tau[k], tau[k]]))))
            messages.append((t_ns, '/arm/joint_torques', 'sensor_msgs/msg/JointState', T['sensor_msgs/msg/JointState'](
                header=_header(t_ns, 'rover_body'), name=list(ARM_JOINTS), position=np.zeros(0),
                velocity=np.zeros(0), effort=0.1 * np.sin(t[k] + np.arange(21)))))
        if k % int(rate_hz) == 0:
            status = T['diagnostic_msgs/msg/DiagnosticStatus'](
                level=0, name='plant_node', message='ok', hardware_id='sim',
                values=[T['diagnostic_msgs/msg/KeyValue'](key='step', value=str(k))])
            messages.append((t_ns, '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
                             T['diagnostic_msgs/msg/DiagnosticArray'](header=_header(t_ns, ''), status=[status])))
    slow = rate_hz / slow_every
    rates = {'/clock': rate_hz, '/plant/truth': rate_hz, '/mpc/status': rate_hz, '/arm/status': rate_hz,
             '/joint_states': slow, '/rover/odom': slow, '/probe/wrench': slow,
             '/mpc/stabilizing_force': slow, '/rover/wheel_torques': slow, '/arm/joint_torques': slow,
             '/diagnostics': 1.0}
    return SyntheticRun(messages, series, rates)


def serialized(run: SyntheticRun) -> list[tuple[int, str, str, bytes]]:
    """The run's messages as CDR bytes (what a raw ROS subscription delivers)."""
    return [(t, topic, typ, bytes(TYPESTORE.serialize_cdr(msg, typ))) for t, topic, typ, msg in run.messages]


PARAMETER_EVENT = 'rcl_interfaces/msg/ParameterEvent'


def parameter_event(t_ns: int, node: str, new: dict[str, float] | None = None,
                    changed: dict[str, float] | None = None) -> tuple[int, str, str, object]:
    """A /parameter_events message of ``node`` (fully qualified) at sim time ``t_ns`` [ns]: double
    parameters declared (``new``) or set (``changed``), as a message of :attr:`SyntheticRun.messages`."""
    def params(values: dict[str, float] | None) -> list:
        return [T['rcl_interfaces/msg/Parameter'](name=name, value=T['rcl_interfaces/msg/ParameterValue'](
            type=3, bool_value=False, integer_value=0, double_value=float(v), string_value='',
            byte_array_value=np.zeros(0, np.uint8), bool_array_value=np.zeros(0, bool),
            integer_array_value=np.zeros(0, np.int64), double_array_value=np.zeros(0), string_array_value=[]))
            for name, v in (values or {}).items()]
    msg = T[PARAMETER_EVENT](stamp=_stamp(t_ns), node=node, new_parameters=params(new),
                             changed_parameters=params(changed), deleted_parameters=[])
    return t_ns, '/parameter_events', PARAMETER_EVENT, msg
