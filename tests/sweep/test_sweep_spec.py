"""Sweep specs: expansion, seeded draws, and every error named before a case runs."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from piperack.sweep.spec import SpecError, check_spec, load_spec, parse_spec

ROOT = Path(__file__).resolve().parents[2]
BASE = 'case1_stabilization.yaml'


def spec_of(tmp_path, text: str, name: str = 'spec.yaml') -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def parsed(tmp_path, axes: dict, **top):
    path = tmp_path / 'spec.yaml'
    return parse_spec(path, {'base': BASE, 'axes': axes, **top})


def test_grid_list_and_draws_expand_in_declared_order(tmp_path):
    spec = parsed(tmp_path, {'a': {'key': 'plant.mu', 'from': 0.5, 'to': 0.7, 'n': 3},
                             'b': {'keys': ['plant.wheel_torque_limit', 'mpc.wheel_torque_limit'],
                                   'values': [0.5, 1.0]},
                             'c': {'key': 'mpc.mass_scale', 'uniform': [0.5, 1.5]},
                             'd': {'keys': ['plant.noise.seed', 'scenario.seed'], 'integers': [0, 9]}},
                  samples=4, seed=3)
    cases = spec.cases()
    assert len(cases) == 3 * 2 * 4
    assert [c.values['a'] for c in cases[:8]] == [0.5] * 8
    assert cases[0].values['b'] == 0.5 and cases[4].values['b'] == 1.0
    assert cases[1].values['a'] == 0.5 and cases[8].values['a'] == 0.6
    # The same draws at every grid point (common random numbers), reproducible from the seed.
    draws = [(c.values['c'], c.values['d']) for c in cases[:4]]
    assert draws == [(c.values['c'], c.values['d']) for c in cases[4:8]]
    assert draws == [(c.values['c'], c.values['d']) for c in parsed(
        tmp_path, {'a': {'key': 'plant.mu', 'from': 0.5, 'to': 0.7, 'n': 3},
                   'b': {'keys': ['plant.wheel_torque_limit', 'mpc.wheel_torque_limit'], 'values': [0.5, 1.0]},
                   'c': {'key': 'mpc.mass_scale', 'uniform': [0.5, 1.5]},
                   'd': {'keys': ['plant.noise.seed', 'scenario.seed'], 'integers': [0, 9]}},
        samples=4, seed=3).cases()[:4]]
    assert all(0.5 <= c <= 1.5 and isinstance(d, int) and 0 <= d <= 9 for c, d in draws)
    assert len({c for c, _ in draws}) == 4
    assert cases[0].assignments == ('plant.mu=0.5', 'plant.wheel_torque_limit=0.5', 'mpc.wheel_torque_limit=0.5',
                                    f'mpc.mass_scale={draws[0][0]!r}', f'plant.noise.seed={draws[0][1]}',
                                    f'scenario.seed={draws[0][1]}')
    assert len({c.key for c in cases}) == len(cases)


def test_grid_values_print_as_they_are_used(tmp_path):
    spec = parsed(tmp_path, {'plant.mu': {'from': -0.4, 'to': 0.4, 'n': 11}})
    values = [c.values['plant.mu'] for c in spec.cases()]
    assert values[1] == -0.32 and values[5] == 0.0
    assert all(yaml.safe_load(a.split('=')[1]) == v for c, v in zip(spec.cases(), values) for a in c.assignments)


@pytest.mark.parametrize('axes, top, where, message', [
    ({'plant.mu': []}, {}, 'axes.plant.mu.values', 'empty axis'),
    ({'plant.mu': {'values': []}}, {}, 'axes.plant.mu.values', 'empty axis'),
    ({'plant.mu': {'from': 0.1, 'to': 0.2, 'n': 0}}, {}, 'axes.plant.mu.n', 'integer >= 1'),
    ({'plant.mu': {'from': 0.1, 'n': 3}}, {}, 'axes.plant.mu.to', 'missing'),
    ({'plant.mu': {'uniform': [1.0, 0.5]}}, {}, 'axes.plant.mu.uniform', 'a < b'),
    ({'plant.mu': {'uniform': [1.0]}}, {}, 'axes.plant.mu.uniform', 'two numbers'),
    ({'plant.mu': {'normal': [0.8, -0.1]}}, {}, 'axes.plant.mu.normal', 'sd > 0'),
    ({'plant.mu': {'integers': [3, 1]}}, {}, 'axes.plant.mu.integers', 'low <= high'),
    ({'plant.mu': {'uniform': [0.5, 1.0], 'values': [1]}}, {}, 'axes.plant.mu', 'exactly one'),
    ({'plant.mu': {'lognormal': [0.5, 1.0]}}, {}, 'axes.plant.mu.lognormal', 'unknown key'),
    ({'plant.mu': [0.5]}, {'samples': 3}, 'samples', 'no random axis'),
    ({'plant.mu': [0.5]}, {'axis': {}}, 'axis', 'did you mean axes'),
    ({'plant.mu': [0.5]}, {'report': {'x': 'theta'}}, 'report.x', 'not a grid or list axis'),
    ({'plant.mu': [0.5], 'mu2': {'key': 'plant.mu', 'values': [1.0]}}, {}, 'axes', 'more than one axis'),
])
def test_bad_specs_name_the_file_and_the_key(tmp_path, axes, top, where, message):
    with pytest.raises(SpecError) as err:
        parsed(tmp_path, axes, **top)
    text = str(err.value)
    assert text.startswith(f'{tmp_path / "spec.yaml"}: {where}:'), text
    assert message in text


def test_unknown_key_and_bad_value_fail_before_any_case(tmp_path):
    path = spec_of(tmp_path, f'base: {BASE}\naxes:\n  mu:\n    key: plant.muu\n    values: [0.5]\n')
    with pytest.raises(SpecError, match=r'spec.yaml: axes.mu: --set plant.muu: unknown key in '
                                        r'case1_stabilization.yaml \(did you mean plant.mu'):
        load_spec(path)
    path = spec_of(tmp_path, f'base: {BASE}\naxes:\n  mu:\n    key: plant.mu\n    values: [0.5, -1.0]\n')
    with pytest.raises(SpecError, match=r'spec.yaml: axes.mu: value -1.0: .*mu: must be >= 0'):
        load_spec(path)
    path = spec_of(tmp_path, f'base: {BASE}\naxes:\n  limit:\n    key: plant.wheel_torque_limit\n    values: [0.5]\n')
    with pytest.raises(SpecError, match=r'axes.limit: value 0.5: .*must agree \(set both\)'):
        load_spec(path)
    path = spec_of(tmp_path, 'base: nowhere.yaml\naxes:\n  plant.mu: [0.5]\n')
    with pytest.raises(SpecError, match=r'spec.yaml: base: scenario file "nowhere.yaml" not found'):
        load_spec(path)
    with pytest.raises(SpecError, match=r'spec.yaml: set\[0\]: --set plant.nope: unknown key'):
        check_spec(parse_spec(tmp_path / 'spec.yaml', {'base': BASE, 'set': ['plant.nope=1'],
                                                       'axes': {'plant.mu': [0.5]}}))


@pytest.mark.parametrize('name, cases', [('case1_region.yaml', 297), ('assist_map.yaml', None),
                                         ('case2_montecarlo.yaml', None)])
def test_ready_made_specs_are_valid(name, cases):
    spec = load_spec(ROOT / 'config' / 'sweeps' / name)
    if cases is not None:
        assert len(spec.cases()) == cases
    assert spec.cases()[0].assignments
