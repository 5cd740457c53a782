"""Strict typed configuration from ROS 2 parameter YAML."""
from dataclasses import dataclass

import pytest

from piperack.core import config
from piperack.core.config import ConfigError


@dataclass(frozen=True)
class Inner:
    gain: float
    names: tuple[str, ...] = ()


@dataclass(frozen=True)
class Outer:
    inner: Inner
    horizon: int = 10
    enabled: bool = True
    mode: str = 'lockstep'

    def validate(self):
        if self.horizon < 1:
            raise ValueError(f'horizon: must be >= 1, got {self.horizon}')


def write(tmp_path, text):
    path = tmp_path / 'params.yaml'
    path.write_text(text)
    return path


def test_loads_node_block_merged_with_shared_block(tmp_path):
    path = write(tmp_path, """
/**:
  ros__parameters:
    ctrl: {inner: {gain: 1.0}, horizon: 5}
my_node:
  ros__parameters:
    ctrl: {inner: {gain: 2, names: [a, b]}}
""")
    cfg = config.load(Outer, path, 'my_node', section='ctrl')
    assert cfg == Outer(inner=Inner(gain=2.0, names=('a', 'b')), horizon=5)
    assert isinstance(cfg.inner.gain, float)


def test_unknown_key_names_key_and_file(tmp_path):
    path = write(tmp_path, 'n:\n  ros__parameters:\n    ctrl: {inner: {gain: 1.0, gian: 2.0}}\n')
    with pytest.raises(ConfigError) as err:
        config.load(Outer, path, 'n', section='ctrl')
    assert 'ctrl.inner.gian' in str(err.value) and str(path) in str(err.value)
    assert 'unknown key' in str(err.value)


@pytest.mark.parametrize('value, fragment', [('"ten"', 'expected an integer'), ('1.5', 'expected an integer'),
                                             ('true', 'expected an integer')])
def test_wrong_type_names_key(tmp_path, value, fragment):
    path = write(tmp_path, f'n:\n  ros__parameters:\n    ctrl: {{inner: {{gain: 1.0}}, horizon: {value}}}\n')
    with pytest.raises(ConfigError, match=fragment) as err:
        config.load(Outer, path, 'n', section='ctrl')
    assert 'ctrl.horizon' in str(err.value)


def test_missing_required_key_and_section(tmp_path):
    path = write(tmp_path, 'n:\n  ros__parameters:\n    ctrl: {horizon: 3}\n')
    with pytest.raises(ConfigError, match=r'ctrl\.inner: required key is missing'):
        config.load(Outer, path, 'n', section='ctrl')
    with pytest.raises(ConfigError, match='other: required section is missing'):
        config.load(Outer, path, 'n', section='other')


def test_missing_file_and_bad_shape(tmp_path):
    with pytest.raises(ConfigError, match='not found'):
        config.load(Outer, tmp_path / 'nope.yaml', 'n')
    path = write(tmp_path, 'n:\n  params: {}\n')
    with pytest.raises(ConfigError, match='ros__parameters'):
        config.read_parameter_file(path)
    path = write(tmp_path, 'n: [\n')
    with pytest.raises(ConfigError, match='not valid YAML'):
        config.read_parameter_file(path)


def test_validate_hook_and_overrides(tmp_path):
    path = write(tmp_path, 'n:\n  ros__parameters:\n    ctrl: {inner: {gain: 1.0}}\n')
    with pytest.raises(ConfigError, match='horizon: must be >= 1'):
        config.load(Outer, path, 'n', section='ctrl', overrides={'horizon': 0})
    cfg = config.load(Outer, path, 'n', section='ctrl', overrides={'inner.gain': 4.0, 'mode': 'realtime'})
    assert cfg.inner.gain == 4.0 and cfg.mode == 'realtime'


def test_non_finite_number_rejected(tmp_path):
    path = write(tmp_path, 'n:\n  ros__parameters:\n    ctrl: {inner: {gain: .nan}}\n')
    with pytest.raises(ConfigError, match='finite'):
        config.load(Outer, path, 'n', section='ctrl')


def test_flatten_roundtrip_and_to_dict():
    tree = {'a': {'b': 1, 'c': {'d': [1, 2]}}, 'e': True}
    assert config.unflatten(config.flatten(tree)) == tree
    assert config.flatten(tree)['a.c.d'] == [1, 2]
    assert config.to_dict(Outer(inner=Inner(1.0, ('x',)))) == {
        'inner': {'gain': 1.0, 'names': ['x']}, 'horizon': 10, 'enabled': True, 'mode': 'lockstep'}
