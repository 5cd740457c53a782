"""piperack's Fast DDS profile (piperack.runtime.dds): every profile's discovery period, and the single-host
profile a node started by hand names for itself."""
from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from piperack import resources
from piperack.deploy.spec import dds_environment, load_deployment
from piperack.runtime.dds import LEASE_ANNOUNCEMENT_S, fastdds_profile, local_dds_environment, use_discovery_profile


def _lease_announcement_s(profile_path) -> float:
    ns = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    period = ET.parse(profile_path).getroot().find('.//f:discovery_config/f:leaseAnnouncement', ns)
    return int(period.find('f:sec', ns).text) + int(period.find('f:nanosec', ns).text) * 1e-9


def test_every_profile_announces_its_participant_every_half_second(tmp_path):
    """Fast DDS's default period is 3 s; a late joiner found an earlier participant only at its next one."""
    d = load_deployment(resources.config_path('deployment_netns.yaml'))
    robot = dds_environment(d, 'plant_host', tmp_path / 'robot')
    local = local_dds_environment(tmp_path / 'local')
    for env in (robot, local):
        assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == env['FASTDDS_DEFAULT_PROFILES_FILE']
        assert _lease_announcement_s(env['FASTRTPS_DEFAULT_PROFILES_FILE']) == pytest.approx(LEASE_ANNOUNCEMENT_S)
    assert LEASE_ANNOUNCEMENT_S == 0.5
    root = ET.parse(local['FASTRTPS_DEFAULT_PROFILES_FILE']).getroot()
    ns = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    assert root.find('.//f:useBuiltinTransports', ns) is None   # one host: shared memory stays on


def test_a_node_started_by_hand_names_the_profile_unless_one_is_named(tmp_path, monkeypatch):
    monkeypatch.setattr('tempfile.tempdir', str(tmp_path))
    environ = {'PATH': '/usr/bin'}
    assert use_discovery_profile(environ) is True
    profile = environ['FASTRTPS_DEFAULT_PROFILES_FILE']
    assert environ['FASTDDS_DEFAULT_PROFILES_FILE'] == profile and profile.startswith(str(tmp_path))
    assert open(profile).read() == fastdds_profile()
    assert [p.name for p in tmp_path.iterdir()] == [profile.rsplit('/', 1)[1]]   # no partial file left
    own = {'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}
    assert use_discovery_profile(own) is False and own == {'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}
