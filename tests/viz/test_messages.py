"""The per-step fast paths of piperack.viz.messages give what rosbags reads and writes, byte for byte."""
import numpy as np
import pytest

from piperack.viz import messages as mx
from piperack.viz.frames import Transform

T = mx.T


def joint_state(ns: int, frame: str, names, positions, little_endian: bool = True) -> bytes:
    msg = T['sensor_msgs/msg/JointState'](header=mx.header(ns, frame), name=list(names),
                                          position=np.asarray(positions, dtype=float), velocity=np.zeros(0),
                                          effort=np.arange(len(names), dtype=float))
    return bytes(mx.TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState', little_endian=little_endian))


@pytest.mark.parametrize('little_endian', [True, False])
def test_joint_states_read_as_rosbags_reads_them(little_endian):
    read = mx.JointStateReader()
    rng = np.random.default_rng(2)
    cases = [(7, '', ['a', 'bb', 'ccc'], rng.normal(size=3)), (8, 'rover_body', ['a', 'bb', 'ccc'], rng.normal(size=3)),
             (9, 'x', ['arm_joint_1', 'w'], rng.normal(size=2)), (2 ** 40 + 3, 'yy', [], []),
             (10, 'x', ['arm_joint_1', 'w'], rng.normal(size=2))]
    for ns, frame, names, positions in cases:   # names kept, changed, emptied and back
        data = joint_state(ns, frame, names, positions, little_endian)
        ref = mx.TYPESTORE.deserialize_cdr(data, 'sensor_msgs/msg/JointState')
        stamp, got_names, got = read(data)
        assert stamp == mx.stamp_ns(ref.header) == ns
        assert got_names == tuple(ref.name) == tuple(names)
        assert np.array_equal(got, ref.position)


@pytest.mark.parametrize('little_endian', [True, False])
def test_odometry_and_wrench_read_as_rosbags_reads_them(little_endian):
    for frame, child in (('world', 'rover_body'), ('', ''), ('w', 'abcde')):
        pose = T['geometry_msgs/msg/Pose'](position=mx.point(0.1, -1.2, 2.2),
                                           orientation=mx.quaternion(0.3, 0.1, -0.2, 0.9))
        twist = T['geometry_msgs/msg/Twist'](linear=T['geometry_msgs/msg/Vector3'](x=1.0, y=2.0, z=3.0),
                                             angular=T['geometry_msgs/msg/Vector3'](x=4.0, y=5.0, z=6.0))
        odom = T['nav_msgs/msg/Odometry'](
            header=mx.header(123_456_789_012, frame), child_frame_id=child,
            pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=np.arange(36.0)),
            twist=T['geometry_msgs/msg/TwistWithCovariance'](twist=twist, covariance=np.zeros(36)))
        data = bytes(mx.TYPESTORE.serialize_cdr(odom, 'nav_msgs/msg/Odometry', little_endian=little_endian))
        assert mx.odometry_pose(data) == (123_456_789_012, (0.1, -1.2, 2.2, 0.3, 0.1, -0.2, 0.9))
        vec = T['geometry_msgs/msg/Vector3']
        wrench = T['geometry_msgs/msg/WrenchStamped'](header=mx.header(55, frame), wrench=T['geometry_msgs/msg/Wrench'](
            force=vec(x=0.5, y=-1.5, z=6.25), torque=vec(x=7.0, y=8.0, z=9.0)))
        data = bytes(mx.TYPESTORE.serialize_cdr(wrench, 'geometry_msgs/msg/WrenchStamped', little_endian=little_endian))
        assert mx.wrench_force(data) == (55, (0.5, -1.5, 6.25))


def test_not_plain_cdr_is_refused():
    with pytest.raises(ValueError, match='not plain CDR'):
        mx.wrench_force(b'\x00\x07\x00\x00' + bytes(60))


def test_tf_encoder_writes_the_bytes_of_tf_message():
    frames = [('world', 'rack_anchor'), ('rack_anchor', 'rover_y_link'), ('a', 'bc'), ('bc', 'probe_tip')]
    encoder = mx.TfEncoder(frames)
    rng = np.random.default_rng(5)
    for stamp in (0, 10_000_000, 43_210_000_001, 2 ** 31 * 1_000_000_000 - 1):
        poses = rng.normal(size=(len(frames), 7))
        expected = mx.tf_message(stamp, [Transform(p, c, tuple(v[:3]), tuple(v[3:]))
                                         for (p, c), v in zip(frames, poses)])
        assert encoder.encode(stamp, poses) == expected


def test_a_template_must_hold_each_number_once():
    data = mx.tf_message(mx.SENTINEL_STAMP_NS, [Transform('a', 'b', (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))])
    with pytest.raises(ValueError, match='not found exactly once'):
        mx.CdrTemplate(data, 1, 1)
    marked = Transform('a', 'b', tuple(mx.sentinels(3)), tuple(mx.sentinels(7)[3:]))
    good = mx.tf_message(mx.SENTINEL_STAMP_NS, [marked])
    with pytest.raises(ValueError, match='2 stamps found, 1 expected'):
        mx.CdrTemplate(mx.tf_message(mx.SENTINEL_STAMP_NS, [marked, marked]), 0, 1)
    assert mx.CdrTemplate(good, 7, 1).fill(5, np.arange(7.0)) == mx.tf_message(
        5, [Transform('a', 'b', (0.0, 1.0, 2.0), (3.0, 4.0, 5.0, 6.0))])
