"""Offline analysis of a recorded run: metrics, the paper's figures and a report, from the bag alone.

Reads with rosbags' AnyReader (message definitions come from the bag).  The labelled status topics
become columns (``piperack.labels``); their time column ``t`` is the message's own ``t`` field when it
has one, otherwise the bag's receive stamp (sim time).  Metrics are ``piperack.metrics.summarize`` of
those columns — the same function the launcher's summary.json uses.

Parameter changes: every ``changed_parameters`` entry of ``/parameter_events`` (not the declarations,
``new_parameters``, which only give the values known before a change) is a :class:`ParameterChange`
at the event's own stamp (sim time), drawn as a vertical line labelled ``node: name old->new`` on the
time-series figures (Fig. 7/8 and Fig. 9), listed in report.md and written to parameter_changes.json.
The old value is the one of the parameter's previous event in the bag (a declaration or a change);
a change of a parameter with no earlier event shows the new value alone.
"""
from __future__ import annotations

import json
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from piperack import interface, labels, metrics
from piperack.bag.recorder import TYPESTORE
from piperack.core import config
from piperack.core.config import ConfigError
from piperack.core.geometry import roll_from_quaternion

TRUTH, MPC, ARM = '/plant/truth', '/mpc/status', '/arm/status'
JOINT_STATES, ODOM, PATH = '/joint_states', '/rover/odom', '/planner/path'
PARAMETER_EVENTS = interface.PARAMETER_EVENTS   # absolute: not under the run's namespace
CHANGES_FILE = 'parameter_changes.json'
LABELLED = (TRUTH, MPC, ARM)
FIGURES = ('fig7_8_mpc.png', 'fig9_force.png', 'ee_path.png', 'arm_snapshots.png')
# The paper's reported numbers (REFERENCE.md) and issue 7's acceptance targets, for the report table.
PAPER = {'theta_ss_error_rad': '0.0269 (Case 2)', 'theta_final_rad': '≈ 0 (Case 1, from −0.1745)',
         'theta_initial_rad': '−0.1745 (Case 1)'}
TARGETS = {'theta_ss_error_rad': '≤ 0.0269', 'ee_pose_reached_error_m': '< 0.005',
           'force_rmse_N': '< 0.3 per plateau', 'force_overshoot_N': '< 10 % of the plateau',
           'min_obstacle_distance_m': '≥ 0.03', 'unplanned_contacts': '0', 'constraint_violations': '0',
           'fell': 'false'}


@dataclass(frozen=True)
class ParameterChange:
    """One parameter set on a node: sim time [s] of the event, the node's name (without namespace), the
    parameter's name, its value before (None: unknown) and after."""

    t: float
    node: str
    name: str
    old: object
    new: object

    @property
    def label(self) -> str:
        """``node: name old->new`` (``node: name = new`` when the old value is unknown)."""
        return (f'{self.node}: {self.name} {_short(self.old)}->{_short(self.new)}' if self.old is not None
                else f'{self.node}: {self.name} = {_short(self.new)}')


def _short(value: object) -> str:
    return f'{value:.6g}' if isinstance(value, float) else str(value)


def parameter_value(value: Any) -> object:
    """The Python value of an rcl_interfaces/msg/ParameterValue as rosbags decodes it (None: not set)."""
    fields = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value', 5: 'byte_array_value',
              6: 'bool_array_value', 7: 'integer_array_value', 8: 'double_array_value', 9: 'string_array_value'}
    if value.type not in fields:
        return None
    out = getattr(value, fields[value.type])
    return out.tolist() if isinstance(out, np.ndarray) else list(out) if isinstance(out, (list, tuple)) else out


class ParameterHistory:
    """Folds /parameter_events in bag order into the changes (:class:`ParameterChange`), remembering
    each parameter's last value (from its declaration or its last change) as the next change's old one."""

    def __init__(self) -> None:
        self.known: dict[tuple[str, str], object] = {}
        self.changes: list[ParameterChange] = []

    def feed(self, event: Any, t_rx: float) -> None:
        """One ParameterEvent; ``t_rx``: its receive stamp [s], used when the event has no stamp."""
        t = event.stamp.sec + event.stamp.nanosec * 1e-9 or t_rx
        node = event.node.rsplit('/', 1)[-1]
        for p in event.new_parameters:
            self.known[(node, p.name)] = parameter_value(p.value)
        for p in event.changed_parameters:
            new = parameter_value(p.value)
            self.changes.append(ParameterChange(t, node, p.name, self.known.get((node, p.name)), new))
            self.known[(node, p.name)] = new


@dataclass
class BagData:
    """The series of one bag that the analysis needs (sim time in seconds)."""

    series: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    joint_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    joint_names: tuple[str, ...] = ()
    joint_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    odom_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    odom_pose: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (y, z, roll) of S in W
    path_yz: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    counts: dict[str, int] = field(default_factory=dict)
    custom: dict[str, str] = field(default_factory=dict)
    namespace: str = ''   # the run's namespace ('' or '/robot1'); the series are keyed by contract name
    parameter_changes: list[ParameterChange] = field(default_factory=list)


def bag_namespace(topics: list[str]) -> str:
    """The namespace a bag was recorded under: the prefix of its /plant/truth (``''`` for the root)."""
    for t in topics:
        if t == TRUTH or t.endswith(TRUTH):
            return t[:-len(TRUTH)]
    return ''


def bag_info(bag_dir: Path) -> dict[str, Any]:
    """The rosbag2 metadata (``rosbag2_bagfile_information``) of ``bag_dir``; ConfigError naming it, in
    one line, when it is not a bag directory, so that a command given the wrong path says so."""
    if not bag_dir.is_dir():
        raise ConfigError(f'{bag_dir}: {"not a directory" if bag_dir.exists() else "no such directory"} '
                          '(a bag is a rosbag2 directory)')
    if not (bag_dir / 'metadata.yaml').exists():
        raise ConfigError(f'{bag_dir}: not a bag directory (no metadata.yaml)')
    raw = config.read_yaml(bag_dir / 'metadata.yaml', 'not a bag directory (no metadata.yaml)')
    info = raw.get('rosbag2_bagfile_information') if isinstance(raw, dict) else None
    if not isinstance(info, dict):
        raise ConfigError(f'{bag_dir / "metadata.yaml"}: not rosbag2 metadata (no rosbag2_bagfile_information)')
    return info


@contextmanager
def open_bag(bag_dir: str | Path) -> Iterator[Any]:
    """An open rosbags AnyReader of the bag, with the message definitions of ROS 2 Jazzy as default;
    ConfigError naming the bag when it is not one (:func:`bag_info`) or its storage cannot be opened."""
    from rosbags.highlevel import AnyReader, AnyReaderError
    bag_dir = Path(bag_dir)
    bag_info(bag_dir)
    try:
        reader = AnyReader([bag_dir], default_typestore=TYPESTORE)
        reader.open()
    except AnyReaderError as exc:
        raise ConfigError(f'{bag_dir}: not a readable bag: {exc}') from exc
    try:
        yield reader
    finally:
        reader.close()


def read_bag(bag_dir: str | Path) -> BagData:
    out = BagData()
    rows: dict[str, list[dict[str, float]]] = {t: [] for t in LABELLED}
    joints: list[tuple[float, list[str], list[float]]] = []
    odom: list[tuple[float, float, float, float]] = []
    with open_bag(bag_dir) as reader:
        out.counts = {c.topic: c.msgcount for c in reader.connections}
        ns = bag_namespace([c.topic for c in reader.connections])
        out.namespace = ns
        contract = {ns + t: t for t in (*LABELLED, JOINT_STATES, ODOM, PATH)}
        contract[PARAMETER_EVENTS] = PARAMETER_EVENTS
        history = ParameterHistory()
        wanted = [c for c in reader.connections if c.topic in contract]
        for conn, stamp, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, conn.msgtype)
            t_rx = stamp * 1e-9
            topic = contract[conn.topic]
            if topic in LABELLED:
                sample = labels.as_mapping(msg.layout.dim[0].label if msg.layout.dim else '', msg.data)
                sample.setdefault('t', t_rx)
                rows[topic].append(sample)
            elif topic == JOINT_STATES:
                joints.append((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
                               list(msg.name), list(msg.position)))
            elif topic == PARAMETER_EVENTS:
                history.feed(msg, t_rx)
            elif topic == ODOM:
                p = msg.pose.pose
                o = p.orientation
                odom.append((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
                             p.position.y, p.position.z, roll_from_quaternion(o.x, o.y, o.z, o.w)))
            else:
                out.path_yz = np.array([[ps.pose.position.y, ps.pose.position.z] for ps in msg.poses])
    out.parameter_changes = history.changes
    out.custom = dict(bag_info(Path(bag_dir)).get('custom_data') or {})
    out.series = {t: metrics.columns(r) for t, r in rows.items()}
    if joints:
        out.joint_names = tuple(joints[0][1])
        out.joint_t = np.array([j[0] for j in joints])
        out.joint_positions = np.array([j[2] for j in joints])
    if odom:
        arr = np.array(odom)
        out.odom_t, out.odom_pose = arr[:, 0], arr[:, 1:]
    return out


def bag_metrics(data: BagData) -> dict[str, object]:
    """summary.json's metrics from a bag: :func:`piperack.metrics.summarize` plus the run's identity."""
    missing = [t for t in LABELLED if not data.series.get(t)]
    if missing:
        raise ValueError(f'bag lacks the labelled topics {missing} the metrics are computed from')
    wall = None
    if 'wall_start_ns' in data.custom and 'wall_end_ns' in data.custom:
        wall = (int(data.custom['wall_end_ns']) - int(data.custom['wall_start_ns'])) * 1e-9
    out = metrics.summarize(data.series[TRUTH], data.series[MPC], data.series[ARM], wall_duration_s=wall)
    out['scenario'] = data.custom.get('scenario')
    out['overrides'] = json.loads(data.custom['overrides']) if 'overrides' in data.custom else None
    out['seed'] = int(data.custom['seed']) if 'seed' in data.custom else None
    return out


def _pipes():
    from piperack.core.params import RackParams
    rack = RackParams()
    return [(rack.support, 'pipe 1 (support)'), (rack.inspected, 'pipe 2 (inspected)')]


def mark_changes(axes, changes: list[ParameterChange]) -> None:
    """A vertical line at each parameter change's time on every axis of ``axes``, its label on the first."""
    for k, change in enumerate(changes):
        for i, a in enumerate(axes):
            a.axvline(change.t, color='m', ls='-.', lw=0.8)
            if i == 0:
                a.annotate(change.label, (change.t, 1.0 - 0.08 * (k % 8)), xycoords=('data', 'axes fraction'),
                           rotation=0, fontsize=7, color='m', ha='left', va='top')


def plot_mpc(data: BagData, path: Path) -> None:
    """Fig. 7/8: (a) theta, theta_dot; (b) u = F_p, tau1, tau2 with bounds; (c-f) F_n1..F_n4 vs 0."""
    import matplotlib.pyplot as plt
    m = data.series[MPC]
    t = m['t']
    fig, ax = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    a = ax[0, 0]
    a.plot(t, m['theta'], label='θ [rad]')
    a.plot(t, m['theta_dot'], label='θ̇ [rad/s]')
    a.set_title('(a) MPC state x = [θ, θ̇]')
    a.legend()
    a = ax[0, 1]
    a.plot(t, m['u_fp'], label='u1 = |F_p| [N] (box ±10 N)')
    for key, bound, colour in (('u_tau1', 'tau1_bound', 'C1'), ('u_tau2', 'tau2_bound', 'C2')):
        a.plot(t, m[key], colour, label=f'{key[2:]} [N m]; dashed: MPC bound')
        a.plot(t, m[bound], colour, ls='--', lw=0.8)
        a.plot(t, -m[bound], colour, ls='--', lw=0.8)
    box = metrics.MetricSettings().tau_limit_Nm
    a.axhline(box, color='k', ls=':', lw=0.8, label=f'±{box:g} N m box of (9)')
    a.axhline(-box, color='k', ls=':', lw=0.8)
    a.set_title('(b) inputs u = [F_p, τ1, τ2] and their bounds')
    a.legend(fontsize=7)
    for i, a in enumerate(ax.flat[2:]):
        k = i + 1
        a.plot(t, m[f'F_n{k}'], label=f'f_n{k}')
        a.axhline(0.0, color='k', ls='--', lw=0.8)
        a.set_title(f'({"cdef"[i]}) f_n{k} {">" if k == 1 else "<"} 0')
    for a in ax[-1]:
        a.set_xlabel('t [s]')
    mark_changes(ax.flat, data.parameter_changes)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_force(data: BagData, path: Path) -> None:
    """Fig. 9: measured (solid) and desired (dashed) contact force along the probe's z axis."""
    import matplotlib.pyplot as plt
    a = data.series[ARM]
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(a['t'], a['f_meas_N'], label='measured')
    ax.plot(a['t'], a['f_des_N'], '--', label='desired')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('force along z of B [N]')
    ax.set_title('Force tracking (Fig. 9)')
    ax.legend()
    mark_changes([ax], data.parameter_changes)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def load_plan(bag_dir: Path) -> dict | None:
    """The planner's ``plan.json`` (``piperack plan``) beside the bag or in its parent (run) directory."""
    for candidate in (bag_dir / 'plan.json', bag_dir.parent / 'plan.json'):
        if candidate.is_file():
            return read_plan(candidate)
    return None


def read_plan(path: Path) -> dict:
    """The plan.json at ``path``; ConfigError naming it, in one line, when it is not a readable JSON file."""
    try:
        plan = json.loads(config.check_input_file(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f'{path}: not a plan (JSON): {exc}') from exc
    if not isinstance(plan, dict):
        raise ConfigError(f'{path}: not a plan (a JSON object)')
    return plan


def potential_map(plan: dict):
    """(GridMap, wavefront potential) rebuilt with the planner's own functions from plan.json's grid,
    obstacles and goal (the last cell of the raw sagittal path)."""
    from piperack.core import planner as pl
    g = plan['grid']
    grid = pl.GridConfig(origin=tuple(g['origin']), size=tuple(g['size']), resolution=g['resolution'],
                         connectivity=g['connectivity'])
    obstacles, inflation = [], 0.0
    for o in plan['obstacles']:
        if o['shape'] == 'circle':
            obstacles.append(pl.Circle(tuple(o['center']), o['radius'], o['name']))
            inflation = o['inflated_radius'] - o['radius']
        else:
            obstacles.append(pl.Rectangle(tuple(o['lower']), tuple(o['upper']), o['name']))
            inflation = o['inflation']
    gmap = pl.build_grid_map(grid, obstacles, inflation)
    goal = gmap.cell_of(np.asarray(plan['sagittal_path']['raw'][-1]))
    return gmap, pl.wavefront(gmap, goal, grid.connectivity)


def plot_path(data: BagData, plan: dict | None, path: Path) -> None:
    """The E-E path in the sagittal plane (y, z of W) over the planner's wavefront potential."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle
    fig, ax = plt.subplots(figsize=(7, 6))
    if plan is not None:
        gmap, potential = potential_map(plan)
        (y0, z0), (y1, z1) = gmap.bounds()
        shown = np.ma.masked_where(potential < 0, potential.astype(float))
        im = ax.imshow(shown.T, origin='lower', cmap='viridis', alpha=0.6, extent=(y0, y1, z0, z1),
                       interpolation='nearest')
        fig.colorbar(im, ax=ax, label='wavefront potential (cells to goal; blank: obstacle)')
    for pipe, name in _pipes():
        ax.add_patch(Circle(pipe.center, pipe.radius, fill=False, color='k'))
        ax.annotate(name, pipe.center, ha='center', fontsize=8)
    truth = data.series[TRUTH]
    ax.plot(truth['ee_y'], truth['ee_z'], label='E-E (truth)')
    if data.path_yz.size:
        ax.plot(data.path_yz[:, 0], data.path_yz[:, 1], 'o--', label='planned waypoints')
    ax.set_aspect('equal')
    ax.set_xlabel('y of W [m]')
    ax.set_ylabel('z of W [m]')
    ax.set_title('E-E path' + ('' if plan is not None else ' (no plan.json with the bag)'))
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_snapshots(data: BagData, path: Path, count: int = 6) -> None:
    """Snapshots of the arm and the rover in the sagittal plane at evenly spaced times."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from piperack.core import model as rm
    from piperack.viz.sagittal import arm_chain_yz
    fig, ax = plt.subplots(figsize=(7, 6))
    for pipe, _ in _pipes():
        ax.add_patch(Circle(pipe.center, pipe.radius, fill=False, color='k'))
    if data.joint_t.size and data.odom_t.size:
        model = rm.load_robot_model()
        mdata = rm.create_data(model)
        index = [data.joint_names.index(n) for n in model.joint_names]
        colours = plt.cm.plasma(np.linspace(0.0, 0.85, count))
        for k, colour in zip(np.linspace(0, data.joint_t.size - 1, count).round().astype(int), colours):
            t = data.joint_t[k]
            pose = data.odom_pose[int(np.argmin(np.abs(data.odom_t - t)))]
            chain = arm_chain_yz(model, mdata, data.joint_positions[k, index], pose)
            ax.plot(chain[:, 0], chain[:, 1], '.-', color=colour, label=f't = {t:.1f} s')
            ax.plot(*pose[:2], 's', color=colour)
    ax.set_aspect('equal')
    ax.set_xlabel('y of W [m]')
    ax.set_ylabel('z of W [m]')
    ax.set_title('Arm snapshots, sagittal plane (square: rover frame S)')
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _fmt(value) -> str:
    if isinstance(value, float):
        return f'{value:.4g}'
    if isinstance(value, dict):
        return ', '.join(f'{k}: {_fmt(v)}' for k, v in value.items())
    return 'n/a' if value is None else str(value)


def write_report(data: BagData, result: dict, out: Path, has_plan: bool) -> Path:
    lines = ['# Run report', '',
             'Computed from the bag alone by `piperack analyze` (definitions: docs/BAGS.md). '
             'θ is the angle of the whole robot\'s centre of mass about the support pipe\'s axis, from the '
             'vertical; the MPC keeps it near 0 with the wheel torques τ1, τ2 and the arm force F_p.', '',
             '| metric | this run | paper | target |', '|---|---|---|---|']
    for key, value in result.items():
        lines.append(f'| {key} | {_fmt(value)} | {PAPER.get(key, "")} | {TARGETS.get(key, "")} |')
    lines += ['', '## Messages in the bag', '', '| topic | messages |', '|---|---|']
    lines += [f'| `{t}` | {n} |' for t, n in sorted(data.counts.items())]
    levels = list(result.get('force_rmse_N') or {})
    captions = {
        'fig7_8_mpc.png': 'MPC state, inputs with their bounds (dashed) and the linearised constraints '
                          'f_n1 > 0, f_n2..4 < 0 (as the paper\'s Fig. 7/8).',
        'fig9_force.png': 'Contact force of the probe on pipe 2: measured vs desired'
                          + (f' ramps {", ".join(levels)} N' if levels else '') + ' (as Fig. 9).',
        'ee_path.png': 'Probe-tip path in the sagittal plane' + (
            ' over the planner\'s wavefront potential.' if has_plan
            else '; no plan.json came with the bag, so the path is shown alone.'),
        'arm_snapshots.png': 'The arm at evenly spaced times, from /joint_states and /rover/odom through '
                             'the robot model\'s forward kinematics.'}
    lines += ['', '## Parameter changes', '']
    lines += ([f'- t = {c.t:.3f} s: {c.label}' for c in data.parameter_changes] or
              ['None in the bag (/parameter_events: changes of the nodes\' parameters during the run).'])
    lines += ['', '## Figures', '']
    for name in FIGURES:
        lines += [f'![{name}]({name})', '', captions[name], '']
    path = out / 'report.md'
    path.write_text('\n'.join(lines))
    return path


def analyze(bag_dir: str | Path, out_dir: str | Path, plan_path: str | Path | None = None
            ) -> tuple[dict[str, object], list[ParameterChange]]:
    """metrics.json, parameter_changes.json, the figures and report.md for one bag; returns the metrics
    and the parameter changes.  ``plan_path``: the
    planner's plan.json when it is not in or beside the bag directory.  ConfigError (nothing written)
    for a path that is not a run's bag or a plan."""
    import matplotlib
    matplotlib.use('Agg')
    bag_dir, out = Path(bag_dir), Path(out_dir)
    data = read_bag(bag_dir)   # everything read, and refused with ConfigError, before anything is written
    try:
        result = bag_metrics(data)
    except ValueError as exc:
        raise ConfigError(f'{bag_dir}: {exc}') from exc
    plan = read_plan(Path(plan_path)) if plan_path is not None else load_plan(bag_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'metrics.json').write_text(json.dumps(result, indent=2, sort_keys=True))
    (out / CHANGES_FILE).write_text(json.dumps([asdict(c) for c in data.parameter_changes], indent=2))
    plot_mpc(data, out / FIGURES[0])
    plot_force(data, out / FIGURES[1])
    plot_path(data, plan, out / FIGURES[2])
    plot_snapshots(data, out / FIGURES[3])
    write_report(data, result, out, plan is not None)
    return result, data.parameter_changes
