"""The Foxglove layout of a piperack run (docs/foxglove/piperack_layout.json, docs/VIEWING.md).

One layout for a bag and for the live view (both carry the same topics): the 3D panel with the robot
(``/robot_description``), its transforms and the scene (``/rack/markers``: the pipes and the planned
path; ``/rack/probe_force``: the probe force), the paper's Fig. 7-9 as
plots, and the diagnostics.  The time series are labelled Float64MultiArrays whose field order is the
publisher's (docs/INTERFACES.md), so the plots do not index ``data[i]``: three user scripts of the
layout look each field up by its label and publish it by name on ``/studio_script/<topic>``.
Foxglove's layout file format (the one its "Import from file" reads): ``configById`` (panel id ->
settings), ``layout`` (the split tree of panel ids), ``userNodes`` (the user scripts).
"""
from __future__ import annotations

import json
from typing import Any

from piperack import interface

# Per labelled topic: the fields the plots read (each a field of docs/INTERFACES.md).
FIELDS: dict[str, tuple[str, ...]] = {
    interface.MPC_STATUS: ('theta', 'theta_dot', 'u_fp', 'u_tau1', 'u_tau2', 'tau1_bound', 'tau2_bound',
                           'F_n1', 'F_n2', 'F_n3', 'F_n4', 'status'),
    interface.ARM_STATUS: ('f_des_N', 'f_meas_N', 'lambda', 'ee_pos_err_m'),
    interface.TRUTH: ('theta', 'theta_dot', 'probe_force_z_N', 'min_obstacle_distance_m'),
}
# (panel id, title, [(topic, field, legend label)])
PLOTS = (
    ('Plot!fig7a', 'Fig. 7/8 (a): MPC state θ, θ̇',
     [(interface.MPC_STATUS, 'theta', 'θ [rad]'), (interface.MPC_STATUS, 'theta_dot', 'θ̇ [rad/s]'),
      (interface.TRUTH, 'theta', 'θ truth [rad]')]),
    ('Plot!fig7b', 'Fig. 7/8 (b): inputs F_p [N], τ1, τ2 [N m] and the MPC bounds',
     [(interface.MPC_STATUS, 'u_fp', 'u1 = F_p'), (interface.MPC_STATUS, 'u_tau1', 'τ1'),
      (interface.MPC_STATUS, 'u_tau2', 'τ2'), (interface.MPC_STATUS, 'tau1_bound', 'τ1 bound'),
      (interface.MPC_STATUS, 'tau2_bound', 'τ2 bound')]),
    ('Plot!fig7cf', 'Fig. 7/8 (c-f): constraint forms f_n1 > 0, f_n2..4 < 0',
     [(interface.MPC_STATUS, f'F_n{k}', f'f_n{k}') for k in range(1, 5)]),
    ('Plot!fig9', 'Fig. 9: force along z of B, measured and desired [N]',
     [(interface.ARM_STATUS, 'f_meas_N', 'measured'), (interface.ARM_STATUS, 'f_des_N', 'desired')]),
)
SCENE = '3D!robot'
DIAGNOSTICS = 'DiagnosticSummary!diagnostics'


def script_topic(topic: str) -> str:
    """The output of the user script of labelled topic ``topic`` (``mpc/status`` -> ``/studio_script/mpc_status``)."""
    return '/studio_script/' + topic.replace('/', '_')


def user_script(topic: str, fields: tuple[str, ...]) -> str:
    """TypeScript of the Foxglove user script publishing ``fields`` of labelled ``topic`` by name."""
    source = interface.resolve(topic)
    typed = ' '.join(f'{f}: number;' for f in fields)
    values = ', '.join(f'{f}: value("{f}")' for f in fields)
    return (f'// piperack: {source} is a labelled Float64MultiArray (field names in layout.dim[0].label,\n'
            f'// joined by ","; docs/INTERFACES.md): publish the plotted fields by name.\n'
            f'import {{ Input }} from "./types";\n\n'
            f'export const inputs = ["{source}"];\n'
            f'export const output = "{script_topic(topic)}";\n\n'
            f'type Output = {{ {typed} }};\n\n'
            f'export default function script(event: Input<"{source}">): Output {{\n'
            f'  const names = (event.message.layout.dim[0]?.label ?? "").split(",");\n'
            f'  const value = (name: string): number => {{\n'
            f'    const i = names.indexOf(name);\n'
            f'    return i >= 0 ? Number(event.message.data[i]) : NaN;\n'
            f'  }};\n'
            f'  return {{ {values} }};\n'
            f'}}\n')


def _plot(title: str, series: list[tuple[str, str, str]]) -> dict[str, Any]:
    return {'foxglovePanelTitle': title, 'xAxisVal': 'timestamp', 'showLegend': True, 'legendDisplay': 'floating',
            'showXAxisLabels': True, 'showYAxisLabels': True, 'isSynced': True,
            'paths': [{'value': f'{script_topic(topic)}.{field}', 'label': label, 'enabled': True,
                       'timestampMethod': 'receiveTime'} for topic, field, label in series]}


def _scene() -> dict[str, Any]:
    # The camera looks at the rack across the pipes' axis (x of W): the paper's sagittal view, in 3D.
    return {'foxglovePanelTitle': 'Robot, pipes, probe force, planned path',
            'followTf': 'world', 'followMode': 'follow-none',
            'cameraState': {'perspective': True, 'distance': 2.6, 'phi': 80.0, 'thetaOffset': 90.0,
                            'targetOffset': [0.0, -1.45, 2.15], 'target': [0.0, 0.0, 0.0],
                            'targetOrientation': [0.0, 0.0, 0.0, 1.0], 'fovy': 45.0, 'near': 0.01, 'far': 100.0},
            'scene': {'transforms': {'showLabel': False, 'axisScale': 0.5}},
            'transforms': {},
            'topics': {interface.resolve('robot_description'): {'visible': True},
                       interface.resolve('rack/markers'): {'visible': True},
                       interface.resolve('rack/probe_force'): {'visible': True}},
            'layers': {'grid': {'layerId': 'foxglove.Grid', 'visible': True, 'frameId': 'world', 'size': 4,
                                'divisions': 40, 'position': [0.0, -1.45, 1.6], 'rotation': [0, 0, 0]}},
            'publish': {'type': 'point', 'poseTopic': '/move_base_simple/goal', 'pointTopic': '/clicked_point',
                        'poseEstimateTopic': '/initialpose'},
            'imageMode': {}}


def _split(direction: str, items: list[Any], shares: list[float] | None = None) -> Any:
    """A Foxglove split tree (binary) over ``items``, ``shares`` of the space each (equal by default)."""
    shares = shares or [1.0] * len(items)
    if len(items) == 1:
        return items[0]
    return {'direction': direction, 'first': items[0], 'second': _split(direction, items[1:], shares[1:]),
            'splitPercentage': round(100.0 * shares[0] / sum(shares), 1)}


def layout() -> dict[str, Any]:
    """The layout as Foxglove's layout file holds it (module docstring)."""
    config: dict[str, Any] = {SCENE: _scene()}
    config.update({pid: _plot(title, series) for pid, title, series in PLOTS})
    config[DIAGNOSTICS] = {'foxglovePanelTitle': 'Diagnostics of every node', 'minLevel': 0, 'pinnedIds': [],
                           'hardwareIdFilter': '', 'topicToRender': interface.resolve(interface.DIAGNOSTICS),
                           'sortByLevel': True}
    right = _split('column', [pid for pid, _, _ in PLOTS] + [DIAGNOSTICS], [1, 1, 1, 1, 0.8])
    scripts = {f'piperack_{topic.replace("/", "_")}': {'name': f'piperack {interface.resolve(topic)} fields',
                                                       'sourceCode': user_script(topic, fields)}
               for topic, fields in FIELDS.items()}
    return {'configById': config, 'globalVariables': {}, 'userNodes': scripts, 'playbackConfig': {'speed': 1.0},
            'layout': _split('row', [SCENE, right], [1.2, 1.0])}


def layout_json() -> str:
    """The committed file's text."""
    return json.dumps(layout(), indent=2, ensure_ascii=False) + '\n'
