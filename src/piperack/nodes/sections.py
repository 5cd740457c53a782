"""The parameter sections each node reads, as dataclasses: what the launcher checks a scenario against.

``NODE_SECTIONS[node]`` maps a section name to its dataclass; key None stands for the node's own block
as one dataclass (the planner's PlannerNodeConfig), the other keys are sections of the node's
parameters merged with ``/**``.  A node absent here checks its own block at start-up.

Only the parameters' modules are imported here, never the nodes': a launcher checks a scenario without
loading what the nodes run with (rclpy messages, PyBullet, OSQP, rosbags, zenoh).  Each node loads
exactly the sections listed here (tests/nodes/test_sections.py).
"""
from __future__ import annotations

from piperack import interface
from piperack.core.arm_params import ArmReferenceParams, HybridParams
from piperack.core.case2 import PlannerNodeConfig, ScenarioConfig
from piperack.core.mpc_params import MpcParams
from piperack.interface import RunParams
from piperack.sim.params import PlantParams
from piperack.sim.state_faults import StateFaults

NODE_SECTIONS: dict[str, dict[str | None, type]] = {
    interface.PLANNER: {None: PlannerNodeConfig, 'scenario': ScenarioConfig, 'run': RunParams},
    interface.MPC: {'mpc': MpcParams, 'run': RunParams},
    interface.ARM: {'arm_controller': HybridParams, 'arm_reference': ArmReferenceParams, 'scenario': ScenarioConfig,
                    'mpc': MpcParams, 'run': RunParams},
    interface.PLANT: {'run': RunParams, 'plant': PlantParams, 'state_faults': StateFaults},
}
