"""The bridge's parameters and endpoints (piperack.bridge.config)."""
from __future__ import annotations

import pytest

from piperack.bridge.config import BridgeConfig, check_endpoint, parse_priorities, route_priority
from piperack.core.config import ConfigError, build


def test_endpoints():
    for good in ('tcp/127.0.0.1:7447', 'tcp/[::1]:7447', 'tls/host.example:7447', 'udp/10.0.0.1:1#iface=lo',
                 'unixsock-stream//tmp/z.sock'):
        assert check_endpoint(good) == good
    for bad in ('127.0.0.1:7447', 'tcp/127.0.0.1', 'tcp/127.0.0.1:', 'tcp/127.0.0.1:70000', 'tcpx/h:1',
                'tcp/127.0.0.1:0', 'tcp/:7447'):
        with pytest.raises(ValueError, match='malformed endpoint'):
            check_endpoint(bad)


@pytest.mark.parametrize('params, where', [
    ({'listen': ['tcp/127.0.0.1']}, 'bridge.listen[0]'),
    ({'connect': ['tcp/1.2.3.4:7447', 'udp/x']}, 'bridge.connect[1]'),
    ({'allow': ['/ok', '([']}, 'bridge.allow[1]'),
    ({'deny': ['*']}, 'bridge.deny[0]'),
    ({'max_frequencies': ['/x=fast']}, 'bridge.max_frequencies'),
    ({'priorities': ['/diagnostics=interactive_high', '/alarm=urgent']}, 'bridge.priorities[1]'),
    ({'priorities': ['/a(=data']}, 'bridge.priorities[0]'),
    ({'drop_policy': 'latest'}, 'bridge.drop_policy'),
    ({'zenoh_to_ros': ['/cmd']}, 'bridge.zenoh_to_ros[0]'),
    ({'mode': 'client'}, 'bridge.connect'),
    ({'mode': 'router'}, 'bridge.mode'),
    ({'namespace': 'robot1'}, 'bridge.namespace'),
    ({'queue_size': 0}, 'bridge.queue_size'),
    ({'alow': ['.*']}, 'bridge.alow'),
])
def test_config_errors_name_the_parameter(params, where):
    # type errors read "bridge.mode: ...", range errors (validate) "bridge: listen[0]: ..."
    with pytest.raises(ConfigError) as error:
        build(BridgeConfig, params, 'f.yaml: bridge')
    section, _, name = where.partition('.')
    assert f'f.yaml: {section}.{name}' in str(error.value) or f'f.yaml: {section}: {name}' in str(error.value)


def test_config_defaults_are_loopback_and_read_only():
    config = build(BridgeConfig, {}, 'f.yaml: bridge')
    assert config.listen == ('tcp/127.0.0.1:7447',) and config.connect == ()
    assert config.writes_topics == ()
    assert not config.topic_filter.selects('/rosout') and config.topic_filter.selects('/joint_states')


def test_shipped_parameter_file_holds_the_defaults():
    from piperack import resources
    from piperack.nodes.zenoh_bridge_node import load_config, params_files

    path = str(resources.config_path('zenoh_bridge.yaml'))
    assert params_files(['node', '--ros-args', '-p', 'x:=1', '--params-file', path]) == [path]
    assert load_config([path]) == BridgeConfig()


def test_priorities_first_match_searched_and_lanes():
    rules = parse_priorities(('/probe=real_time', '/diagnostics=interactive_high', 'status=data_high'))
    assert route_priority(rules, '/diagnostics') == 'interactive_high'
    assert route_priority(rules, '/probe/diagnostics') == 'real_time'  # first match wins, searched
    assert route_priority(rules, '/mpc/status') == 'data_high'
    assert route_priority(rules, '/joint_states') == 'data'
    config = build(BridgeConfig, {'priorities': ['/x=background', '/y=real_time']}, 'f.yaml: bridge')
    assert config.lanes == ('real_time', 'data', 'background')  # highest first, data always
    assert BridgeConfig().lanes == ('interactive_high', 'data')


def test_unknown_priority_error_names_the_entry_and_the_choices():
    with pytest.raises(ConfigError) as error:
        build(BridgeConfig, {'priorities': ['/diagnostics=interactive_high', '/alarm=urgent']}, 'f.yaml: bridge')
    assert str(error.value) == ("f.yaml: bridge: priorities[1]: '/alarm=urgent': unknown zenoh priority 'urgent', "
                                'expected one of real_time, interactive_high, interactive_low, data_high, data, '
                                'data_low, background')
