"""planner_node: the offline Case-2 plan (piperack.core.case2, Sec. 5) published once, latched.

At start it plans from the scenario file it was given (``--params-file``: the ``/**`` scenario block
and this node's block), publishes /planner/ee_trajectory (every control tick of the plan, in W) and
/planner/path (the knots), both transient-local, and then only keeps them available.  A planning
failure is an ERROR and exit status 1 (the launcher stops the run naming this node).

It follows sim time (``use_sim_time``, for its /diagnostics stamps) but needs no sample at once: its
only subscription, the TimeSource's /clock, is taken in batches every ``RECEPTION_BATCH_S``
(piperack.nodes.executor; /clock is best effort with a depth of 1, so only the newest is taken),
instead of a wake-up of this process in every control period.
"""
from __future__ import annotations

import sys

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from trajectory_msgs.msg import MultiDOFJointTrajectory

from piperack import interface, resources
from piperack.core.case2 import plan_case2
from piperack.core.model import load_robot_model
from piperack.interface import RunParams
from piperack.nodes import common
from piperack.nodes import conversions as cv

RECEPTION_BATCH_S = 0.1


class PlannerNode(common.PiperackNode):
    reception_batch_s = RECEPTION_BATCH_S

    def __init__(self) -> None:
        super().__init__(interface.PLANNER)
        world = resources.world_files(common.load_section(self, RunParams, 'run').world_dir)
        plan = plan_case2(common.params_file(), model=load_robot_model(world.robot_urdf))
        samples = plan.samples()
        self.pub_traj = self.create_publisher(MultiDOFJointTrajectory, interface.EE_TRAJECTORY, common.LATCHED)
        self.pub_path = self.create_publisher(Path, interface.PLANNER_PATH, common.LATCHED)
        self.pub_traj.publish(cv.trajectory_msg(samples, 0))
        path = Path()
        path.header.frame_id = cv.WORLD_FRAME
        for p in plan.waypoints:
            pose = PoseStamped()
            pose.header.frame_id = cv.WORLD_FRAME
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in p)
            pose.pose.orientation.w = 1.0
            path.poses.append(pose)
        self.pub_path.publish(path)
        self.diagnostics.report('OK', 'plan published', samples=len(samples), duration_s=f'{plan.duration:.3f}',
                                waypoints=len(plan.waypoints))


def main(args: list[str] | None = None) -> int:
    return common.main_for(PlannerNode, args)


if __name__ == '__main__':
    sys.exit(main())
