"""The viewer's messages from the contract's: transforms per paired step, the scene, the latched ones."""
import numpy as np
import pytest

from piperack.core.model import WHEEL_JOINTS
from piperack.core.params import RackParams
from piperack.viz import messages as mx
from piperack.viz import scene
from piperack.viz.frames import RobotFrames

T = mx.T
NAMES = [f'arm_joint_{i}' for i in range(1, 22)] + list(WHEEL_JOINTS)


@pytest.fixture(scope='module')
def frames() -> RobotFrames:
    return RobotFrames()


@pytest.fixture
def stream(frames) -> scene.ViewerStream:
    return scene.ViewerStream(frames, RackParams())


def joints(ns: int, names=NAMES) -> bytes:
    return mx.serialize(T['sensor_msgs/msg/JointState'](
        header=mx.header(ns, ''), name=list(names), position=np.zeros(len(names)), velocity=np.zeros(0),
        effort=np.zeros(0)))


def odom(ns: int, y=-1.2, z=2.2, roll=0.1) -> bytes:
    pose = T['geometry_msgs/msg/Pose'](position=mx.point(0.0, y, z),
                                       orientation=mx.quaternion(np.sin(roll / 2), 0.0, 0.0, np.cos(roll / 2)))
    twist = T['geometry_msgs/msg/Twist'](linear=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0),
                                         angular=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0))
    return mx.serialize(T['nav_msgs/msg/Odometry'](
        header=mx.header(ns, 'world'), child_frame_id='rover_body',
        pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=np.zeros(36)),
        twist=T['geometry_msgs/msg/TwistWithCovariance'](twist=twist, covariance=np.zeros(36))))


def wrench(ns: int, fz: float) -> bytes:
    vec = T['geometry_msgs/msg/Vector3']
    return mx.serialize(T['geometry_msgs/msg/WrenchStamped'](
        header=mx.header(ns, 'probe_tip'),
        wrench=T['geometry_msgs/msg/Wrench'](force=vec(x=0.0, y=0.0, z=fz), torque=vec(x=0.0, y=0.0, z=0.0))))


def test_one_tf_per_step_once_joints_and_odometry_of_its_stamp_are_in(stream):
    assert stream.feed('joint_states', joints(10)) == []
    out = stream.feed('rover/odom', odom(10))
    assert [t for t, _ in out] == ['tf']
    tf = mx.deserialize(out[0][1], mx.TF)
    assert len(tf.transforms) == 33 and {mx.stamp_ns(t.header) for t in tf.transforms} == {10}
    pose = scene.rover_pose(mx.odometry_pose(odom(10))[1])
    assert pose == pytest.approx((-1.2, 2.2, 0.1), abs=1e-15)
    assert out[0][1] == mx.tf_message(10, stream.frames.transforms(NAMES, np.zeros(25), *pose))   # rosbags' bytes
    assert stream.feed('rover/odom', odom(10)) == []      # the same step again: nothing new
    assert stream.feed('rover/odom', odom(20)) == []      # odometry ahead of the joints: wait
    assert [t for t, _ in stream.feed('joint_states', joints(20))] == ['tf']
    assert stream.feed('plant/truth', b'\x00\x01\x00\x00') == []   # not an input of the stream


def path_message(ns: int, ys) -> bytes:
    return mx.serialize(T['nav_msgs/msg/Path'](header=mx.header(ns, 'world'), poses=[
        T['geometry_msgs/msg/PoseStamped'](header=mx.header(ns, 'world'), pose=T['geometry_msgs/msg/Pose'](
            position=mx.point(0.0, y, 2.3), orientation=mx.quaternion(0, 0, 0, 1))) for y in ys]))


def test_scene_pipes_path_and_force_arrow(stream):
    """The pipes and the path: latched, again when the path comes; the force arrow: one per wrench."""
    (topic, data), = stream.feed('planner/path', path_message(5, (-1.3, -1.5, -1.7)))
    assert topic == 'rack/markers' and scene.MARKERS in scene.LATCHED
    markers = {m.ns: m for m in mx.deserialize(data, mx.MARKERS).markers}
    assert set(markers) == {'pipes', 'planned_path'}
    rack = RackParams()
    assert markers['pipes'].scale.x == pytest.approx(2 * rack.support.radius)
    assert markers['pipes'].scale.z == pytest.approx(rack.support.length)
    assert markers['planned_path'].type == scene.LINE_STRIP
    assert [p.y for p in markers['planned_path'].points] == [-1.3, -1.5, -1.7]
    assert all(m.lifetime.sec == m.lifetime.nanosec == 0 for m in markers.values())   # kept until replaced
    assert dict(stream.static())['rack/markers'] == data    # what a viewer subscribing later gets
    (topic, data), = stream.feed('probe/wrench', wrench(30, 6.0))
    assert topic == 'rack/probe_force' and scene.OUTPUTS[topic] == mx.MARKER
    arrow = mx.deserialize(data, mx.MARKER)
    assert arrow.ns == 'probe_force' and arrow.type == scene.ARROW
    assert arrow.header.frame_id == 'probe_tip' and mx.stamp_ns(arrow.header) == 30
    assert arrow.points[1].z == pytest.approx(6.0 * scene.FORCE_SCALE_M_PER_N)
    assert data == mx.serialize(scene.force_marker(30, (0.0, 0.0, 6.0)))   # rosbags' bytes
    assert [t for t, _ in stream.feed('probe/wrench', wrench(40, 3.0))] == ['rack/probe_force']


def test_the_scene_before_the_path_has_the_pipes(stream):
    scene_markers = mx.deserialize(dict(stream.static())['rack/markers'], mx.MARKERS).markers
    assert [(m.ns, m.id, m.header.frame_id) for m in scene_markers] == [('pipes', 0, 'support_pipe'),
                                                                         ('pipes', 1, 'inspected_pipe')]


def test_static_messages_carry_the_urdf_and_the_rack(stream, frames):
    (d_topic, d), (s_topic, s), (m_topic, _) = stream.static()
    assert (d_topic, s_topic, m_topic) == ('robot_description', 'tf_static', 'rack/markers')
    assert mx.deserialize(d, mx.STRING).data == frames.urdf_path.read_text()
    tf = {t.child_frame_id: t for t in mx.deserialize(s, mx.TF).transforms}
    assert tf['inspected_pipe'].header.frame_id == 'rack_base'
    assert tf['inspected_pipe'].transform.translation.y == RackParams().inspected.center[0]


def test_joint_states_that_do_not_match_the_urdf(stream):
    with pytest.raises(ValueError, match=r"joint_states \(stamp 10 ns\) do not match the URDF piperack.urdf: "
                                         r"lacks URDF joints \['wheel_2_rear'\]"):
        stream.feed('joint_states', joints(10, NAMES[:-1]))


def test_steps_whose_callbacks_interleave_each_get_their_tf(stream):
    """Two periods in flight: joints of t1 and t2 arrive before the odometry of t1."""
    assert stream.feed('joint_states', joints(10)) == []
    assert stream.feed('joint_states', joints(20)) == []
    first = stream.feed('rover/odom', odom(10))
    second = stream.feed('rover/odom', odom(20))
    stamps = [mx.stamp_ns(mx.deserialize(d, mx.TF).transforms[0].header) for _, d in first + second]
    assert stamps == [10, 20]
