"""Read-only by default: Zenoh -> ROS only for the topics `zenoh_to_ros` names (separate processes),
under the bridge namespace's keys."""
from __future__ import annotations

import json
import textwrap

import pytest
from rosbags.typesys import Stores, get_typestore

from piperack.bridge.tokens import QosKey, route_token

from bridge_helpers import PYTHON, bridge_args, client_session, free_port, ros_env, wait_for, write_bridge_params

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(90)]

LISTENER = textwrap.dedent('''
    import json, sys, time
    import rclpy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('listener')
    got = {'/cmd/text': [], '/other': []}
    for topic in got:
        node.create_subscription(String, topic, lambda m, t=topic: got[t].append(m.data), 10)
    print('ready', flush=True)
    deadline = time.monotonic() + 30
    while len(got['/cmd/text']) < 3 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps({'got': got, 'other_publishers': node.count_publishers('/other')}), flush=True)
''')


def test_only_allow_listed_topics_reach_ros(processes, tmp_path):
    typestore = get_typestore(Stores.ROS2_JAZZY)
    env = ros_env()
    endpoint = f'tcp/127.0.0.1:{free_port()}'
    params = write_bridge_params(tmp_path / 'bridge.yaml', listen=[endpoint], namespace='/robot1',
                                 zenoh_to_ros=['/cmd/text=std_msgs/msg/String'])
    bridge = processes.start('bridge', bridge_args(params), env)
    listener = processes.start('listener', [PYTHON, '-c', LISTENER], env)
    session = client_session(endpoint)
    tokens: list[str] = []
    liveliness = session.liveliness().declare_subscriber('@/*/@ros2_lv/**', lambda s: tokens.append(
        str(s.key_expr)), history=True)
    wait_for(lambda: 'ready' in processes.output(listener)[0], 30, 'ROS listener')
    String = typestore.types['std_msgs/msg/String']

    def put_both() -> bool:
        session.put('robot1/cmd/text', bytes(typestore.serialize_cdr(String(data='hello ros'), 'std_msgs/msg/String')))
        session.put('robot1/other', bytes(typestore.serialize_cdr(String(data='must not pass'), 'std_msgs/msg/String')))
        return listener.poll() is not None

    wait_for(put_both, 40, 'the listener to receive 3 samples', period=0.1)
    result = json.loads(processes.output(listener)[0].strip().splitlines()[-1])
    zid = str(next(iter(session.info.peers_zid())))
    liveliness.undeclare()
    session.close()
    assert bridge.poll() is None, processes.output(bridge)[1]
    assert result['got']['/cmd/text'][:3] == ['hello ros'] * 3
    assert result['got']['/other'] == [] and result['other_publishers'] == 0
    hash_ = typestore.hash_rihs01('std_msgs/msg/String')
    assert route_token('MS', zid, 'robot1/cmd/text', 'std_msgs/msg/String',
                       QosKey('reliable', 'volatile', 'keep_last', 10, hash_)) in tokens
    assert f'@/{zid}/@ros2_lv/MS/robot1§cmd§text/std_msgs§msg§String/:1:0:0,10:typehash={hash_};' in tokens
    assert not any('cmd§text/' in t for t in tokens if '/MP/' in t)  # never echoed back to Zenoh
    # the namespace prefixes the bridge's ROS -> Zenoh keys too
    assert any(t.startswith(f'@/{zid}/@ros2_lv/MP/robot1§diagnostics/diagnostic_msgs§msg§DiagnosticArray/')
               for t in tokens)
