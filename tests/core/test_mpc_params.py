"""Parameters of the Section-6 MPC (piperack.core.mpc_params): the ROS 2 parameter file and validation."""
from __future__ import annotations

import pytest

from piperack.core.config import ConfigError
from piperack.core.mpc_params import MpcParams, load_mpc_params


def test_params_load_from_ros_parameter_file(tmp_path):
    f = tmp_path / 'case.yaml'
    f.write_text('mpc_node:\n  ros__parameters:\n    mpc:\n      horizon: 12\n      use_arm_force: false\n'
                 '      model_form: point_mass\n      r_diag: [0.1, 0.02, 0.02]\n')
    p = load_mpc_params(f)
    assert (p.horizon, p.use_arm_force, p.model_form, p.r_diag) == (12, False, 'point_mass', (0.1, 0.02, 0.02))
    f.write_text('mpc_node:\n  ros__parameters:\n    mpc:\n      horizn: 12\n')
    with pytest.raises(ConfigError, match='horizn'):
        load_mpc_params(f)
    f.write_text('mpc_node:\n  ros__parameters:\n    mpc:\n      model_form: rigid\n')
    with pytest.raises(ConfigError, match='model_form'):
        load_mpc_params(f)


@pytest.mark.parametrize('field, value, reason', [
    ('horizon', 0, 'horizon: must be >= 1'), ('terminal_facets', 2, 'terminal_facets: must be >= 3'),
    ('sample_time', 0.0, 'sample_time: must be > 0'), ('r_diag', (0.1, 0.0, 0.01), 'r_diag > 0'),
    ('target_wheel_share', 1.5, r'target_wheel_share: must be in \(0, 1\]')])
def test_params_out_of_range_are_refused(field, value, reason):
    MpcParams().validate()
    with pytest.raises(ValueError, match=reason):
        MpcParams(**{field: value}).validate()
