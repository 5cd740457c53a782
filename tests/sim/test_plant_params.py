"""PlantParams loading (strict ROS 2 parameter YAML)."""
from __future__ import annotations

import pytest

from piperack import resources
from piperack.core.config import ConfigError
from piperack.sim.params import PlantParams, load_plant_params


def test_committed_config_is_the_default():
    prm = load_plant_params(resources.config_path('plant.yaml'))
    assert prm == PlantParams()
    assert prm.substeps == 10 and prm.time_step == pytest.approx(1e-3)


def test_overrides_and_strictness(tmp_path):
    path = tmp_path / 'plant.yaml'
    path.write_text('plant_node:\n  ros__parameters:\n    plant:\n      mu: 0.5\n      noise: {seed: 7}\n')
    prm = load_plant_params(path, overrides={'physics_rate': 2000.0})
    assert prm.mu == 0.5 and prm.noise.seed == 7 and prm.substeps == 20
    path.write_text('plant_node:\n  ros__parameters:\n    plant:\n      friction: 0.5\n')
    with pytest.raises(ConfigError, match='plant.friction: unknown key'):
        load_plant_params(path)
    path.write_text('plant_node:\n  ros__parameters:\n    plant:\n      control_period: 0.0105\n')
    with pytest.raises(ConfigError, match='whole number of physics steps'):
        load_plant_params(path)
