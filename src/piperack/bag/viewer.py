"""The viewer's topics in a bag: written live by the recorder, or added to an old bag (``bag augment``).

:class:`BagViewer` puts what piperack.viz.scene.ViewerStream makes of the recorded messages into the
same :class:`~piperack.bag.recorder.BagRecorder`, under the run's namespace: ``robot_description``,
``tf_static`` and ``rack/markers`` (the pipes) at the start with latched QoS (transient local, the
topic's newest message is what a late reader gets) and stamp 0, ``rack/markers`` again (the pipes and
the planned path) when the path comes; ``tf`` and ``rack/probe_force`` stamped like the message that
completed them.  :func:`augment` copies a bag recorded before them into a new bag with
them added; the input is never touched, and the output appears only once it is complete.
"""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from piperack import interface
from piperack.bag.recorder import BagRecorder, qos_profile
from piperack.core.params import load_description
from piperack.viz import scene
from piperack.viz.frames import RobotFrames

# rmw numbering: KEEP_LAST = 1; RELIABLE = 1; TRANSIENT_LOCAL = 1, VOLATILE = 2.
LATCHED_QOS = qos_profile(history=1, depth=1, reliability=1, durability=1)
STREAM_QOS = qos_profile(history=1, depth=10, reliability=1, durability=2)


def viewer_stream(urdf: str | Path | None = None, world_dir: str | Path = '') -> scene.ViewerStream:
    """The stream of the plant's robot and rack: those of the run's world (``run.world_dir``, the files
    the plant loads; '' the package's config/robot.yaml and urdf/), the robot's URDF ``urdf`` if given."""
    from piperack import resources
    world = resources.world_files(world_dir)
    return scene.ViewerStream(RobotFrames(urdf or world.robot_urdf), load_description(world.description).rack)


class BagViewer:
    """Writes the viewer's topics into ``recorder`` beside the recorded ones (module docstring)."""

    def __init__(self, recorder: BagRecorder, stream: scene.ViewerStream, namespace: str = '') -> None:
        self.recorder = recorder
        self.stream = stream
        self.namespace = namespace
        for name, msgtype in scene.OUTPUTS.items():
            recorder.add_topic(self.topic(name), msgtype, [LATCHED_QOS if name in scene.LATCHED else STREAM_QOS])
        for name, data in stream.static():
            recorder.write(self.topic(name), data, stamp_ns=0)

    def topic(self, name: str) -> str:
        return interface.resolve(name, self.namespace)

    def feed(self, topic: str, data: bytes, stamp_ns: int | None = None) -> None:
        """After recording ``data`` of (full) topic ``topic``: record what it completes."""
        name = interface.relative(topic, self.namespace)
        if name in scene.INPUTS:
            for out, payload in self.stream.feed(name, data):
                self.recorder.write(self.topic(out), payload, stamp_ns=stamp_ns)


def augment(bag: Path, out: Path, urdf: str | Path | None = None) -> dict[str, int]:
    """Copy ``bag`` into a new bag ``out`` with the viewer's topics added; their message counts.

    ValueError (nothing written) when ``out`` exists, the bag already has them, lacks joint states or
    odometry, or its joint states do not match the URDF."""
    from piperack.bag.analyze import bag_info, bag_namespace, open_bag
    if out.exists():
        raise ValueError(f'{out}: exists (bag augment never overwrites)')
    stream = viewer_stream(urdf)
    custom = {**(bag_info(bag).get('custom_data') or {}), 'augmented_from': bag.name}
    with open_bag(bag) as reader:
        topics = {c.topic for c in reader.connections}
        ns = bag_namespace(sorted(topics))
        present = sorted(t for t in (interface.resolve(n, ns) for n in scene.OUTPUTS) if t in topics)
        if present:
            raise ValueError(f'{bag}: already has {present}')
        for needed in (scene.JOINT_STATES, scene.ODOM):
            if interface.resolve(needed, ns) not in topics:
                raise ValueError(f'{bag}: no {interface.resolve(needed, ns)} messages: the robot cannot be placed')
        joints = [c for c in reader.connections if c.topic == interface.resolve(scene.JOINT_STATES, ns)]
        for _, _, raw in reader.messages(connections=joints):  # the first one: the names must match
            stream.frames.check_joint_names(reader.deserialize(raw, joints[0].msgtype).name,
                                            f'{bag}: {joints[0].topic}')
            break
        else:
            raise ValueError(f'{bag}: {joints[0].topic} has no messages: the robot cannot be placed')
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix='.augment-', dir=out.parent))
        try:
            recorder = BagRecorder(staging / out.name, custom_data=custom, record_wall_clock=False,
                                   checkpoint_period_ns=2 ** 62)
            viewer = BagViewer(recorder, stream, ns)
            for conn, stamp, raw in reader.messages():
                recorder.add_topic(conn.topic, conn.msgtype, conn.ext.offered_qos_profiles)
                recorder.write(conn.topic, bytes(raw), stamp_ns=stamp)
                viewer.feed(conn.topic, bytes(raw), stamp_ns=stamp)
            recorder.close()
            (staging / out.name).rename(out)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    return {t: s.written for t, s in recorder.stats.items() if interface.relative(t, ns) in scene.OUTPUTS}
