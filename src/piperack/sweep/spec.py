"""Sweep specifications: parsing, checking against the base scenario, expansion into cases.

A spec (YAML, docs/SWEEP.md) names a base scenario and axes.  An axis sets one value on one or more
``--set`` keys (several keys when two sections must agree, e.g. ``plant.initial_theta`` and
``scenario.initial_theta``; ``as_list: true`` sets each as a one-element list, for list-valued keys such
as ``scenario.force_reference.levels_N``) and takes its values from a grid ``{from, to, n}``, a list, or a seeded
random draw ``{uniform: [a, b]}``, ``{normal: [mean, sd]}``, ``{integers: [low, high]}`` (inclusive).

The cases are the Cartesian product of the grid and list axes (first axis slowest) times ``samples``
Monte Carlo draws of the random axes.  The draws come from one generator seeded by ``seed`` and are
the same for every grid point (common random numbers: differences between grid points are not draw
noise).  Every spec error is a :class:`SpecError` naming the file and the key, raised before any case
runs: :func:`load_spec` also applies every case's overrides to the base scenario and validates them.
"""
from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping, Sequence

import numpy as np
import yaml

from piperack import resources
from piperack.core import config
from piperack.core.config import ConfigError
from piperack.launch import scenario as scn

AxisKind = Literal['grid', 'list', 'uniform', 'normal', 'integers']
RANDOM_KINDS = ('uniform', 'normal', 'integers')
SPEC_KEYS = frozenset({'base', 'description', 'duration', 'time_limit_s', 'seed', 'samples', 'set', 'axes',
                       'report'})
REPORT_KEYS = frozenset({'x', 'y', 'bound', 'bounds', 'marks', 'worst'})
BOUND_KINDS = ('min', 'max', 'above', 'below')   # value >= min, <= max, > above, < below
AXIS_VALUE_KEYS = frozenset({'from', 'to', 'n', 'values', 'uniform', 'normal', 'integers'})
DEFAULT_TIME_LIMIT_S = 600.0
SIGNIFICANT_DIGITS = 12   # grid values are rounded so that a value prints as it is used


class SpecError(ConfigError):
    """A sweep spec that cannot run (the message names the file and the key)."""


@dataclass(frozen=True)
class Axis:
    """One dimension of the sweep: ``keys`` all take the same value."""

    name: str
    keys: tuple[str, ...]
    kind: AxisKind
    values: tuple[Any, ...] = ()            # grid and list axes
    params: tuple[float, float] = (0.0, 0.0)   # random axes: (a, b), (mean, sd) or (low, high)
    as_list: bool = False                   # the keys take the one-element list [value]

    @property
    def random(self) -> bool:
        return self.kind in RANDOM_KINDS

    def draw(self, rng: np.random.Generator, n: int) -> list[Any]:
        """``n`` draws of a random axis (floats rounded like the grids, integers as int)."""
        a, b = self.params
        if self.kind == 'uniform':
            return [_round(v) for v in rng.uniform(a, b, n)]
        if self.kind == 'normal':
            return [_round(v) for v in rng.normal(a, b, n)]
        return [int(v) for v in rng.integers(int(a), int(b), n, endpoint=True)]


@dataclass(frozen=True)
class Mark:
    """A named point of the maps (the paper's cases): axis name -> value."""

    label: str
    at: dict[str, float]


@dataclass(frozen=True)
class MetricBound:
    """A bound of a metric that a case must keep to hold: ``column`` (a summary column of the table, or a
    pattern such as ``force_rmse_N_*``: every matching column) ``kind`` (min, max, above, below) ``value``."""

    column: str
    kind: str
    value: float

    def broken(self, observed: float) -> bool:
        """Whether ``observed`` breaks the bound (a missing or NaN value breaks none)."""
        if observed is None or not math.isfinite(observed):
            return False
        return {'min': observed < self.value, 'max': observed > self.value,
                'above': observed <= self.value, 'below': observed >= self.value}[self.kind]

    @property
    def text(self) -> str:
        return f'{self.column} {dict(min=">=", max="<=", above=">", below="<")[self.kind]} {self.value:g}'


@dataclass(frozen=True)
class ReportSpec:
    """What the report draws: map axes, the torque bound, marks, how many worst cases to list, and the
    metric bounds a case that started must keep to count as held (else it failed)."""

    x: str | None = None
    y: str | None = None
    bound: bool = False
    marks: tuple[Mark, ...] = ()
    worst: int = 5
    bounds: tuple[MetricBound, ...] = ()


@dataclass(frozen=True)
class Case:
    """One run: its index in the expansion, the axes' values and the ``--set`` assignments."""

    index: int
    values: dict[str, Any]
    assignments: tuple[str, ...]

    @property
    def key(self) -> str:
        """A digest of the assignments: the same case has the same key in every sweep of the spec."""
        return hashlib.sha1('\n'.join(self.assignments).encode()).hexdigest()[:12]


@dataclass(frozen=True)
class SweepSpec:
    path: Path
    base: Path
    axes: tuple[Axis, ...]
    fixed: tuple[str, ...] = ()             # assignments of every case
    duration: float | None = None           # sim time of a case [s] (None: the scenario's)
    time_limit_s: float = DEFAULT_TIME_LIMIT_S   # wall time of a case [s]
    seed: int = 0
    samples: int = 1
    description: str = ''
    report: ReportSpec = field(default_factory=ReportSpec)

    @property
    def grid_axes(self) -> tuple[Axis, ...]:
        return tuple(a for a in self.axes if not a.random)

    @property
    def random_axes(self) -> tuple[Axis, ...]:
        return tuple(a for a in self.axes if a.random)

    @property
    def monte_carlo(self) -> bool:
        return bool(self.random_axes)

    def cases(self) -> list[Case]:
        """Every case, in expansion order."""
        rng = np.random.default_rng(self.seed)
        draws = {a.name: a.draw(rng, self.samples) for a in self.random_axes}
        n_draws = self.samples if self.random_axes else 1
        out: list[Case] = []
        for combo in itertools.product(*(a.values for a in self.grid_axes)):
            for s in range(n_draws):
                values = dict(zip((a.name for a in self.grid_axes), combo))
                values.update({name: d[s] for name, d in draws.items()})
                values = {a.name: values[a.name] for a in self.axes}   # declared order
                out.append(Case(len(out), values, self.assignments(values)))
        return out

    def assignments(self, values: Mapping[str, Any]) -> tuple[str, ...]:
        """The ``--set`` assignments of the case with these axis values (fixed ones first)."""
        out = list(self.fixed)
        if self.duration is not None:
            out.append(f'run.duration={_format(self.duration)}')
        for axis in self.axes:
            value = [values[axis.name]] if axis.as_list else values[axis.name]
            out += [f'{key}={_format(value)}' for key in axis.keys]
        return tuple(out)

    def fingerprint(self) -> str:
        """Digest of the base scenario's text and every case: a resumed sweep must have the same."""
        h = hashlib.sha1(self.base.read_bytes())
        for case in self.cases():
            h.update(('\n' + '\n'.join(case.assignments)).encode())
        h.update(f'\n{self.time_limit_s!r}'.encode())
        return h.hexdigest()[:16]


def _round(v: float) -> float:
    return float(f'{float(v):.{SIGNIFICANT_DIGITS}g}') + 0.0   # + 0.0: no -0.0


def _format(value: Any) -> str:
    """A value as YAML that reads back to the same value."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    return json.dumps(value) if isinstance(value, (list, str)) else str(value)


# ---------------------------------------------------------------- parsing

def _err(path: Path, where: str, message: str) -> SpecError:
    return SpecError(f'{path}: {where}: {message}')


def _number(path: Path, where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _err(path, where, f'expected a finite number, got {value!r}')
    return float(value)


def _pair(path: Path, where: str, value: Any) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise _err(path, where, f'expected two numbers [a, b], got {value!r}')
    return _number(path, where, value[0]), _number(path, where, value[1])


def _axis(path: Path, name: str, raw: Any) -> Axis:
    where = f'axes.{name}'
    if isinstance(raw, (list, tuple)):
        raw = {'values': list(raw)}
    if not isinstance(raw, Mapping):
        raise _err(path, where, f'expected a list of values or a mapping ({{from, to, n}}, {{values}}, '
                   f'{{uniform}}, {{normal}}, {{integers}}), got {raw!r}')
    raw = dict(raw)
    keys: Any = raw.pop('keys', None)
    key = raw.pop('key', None)
    as_list = raw.pop('as_list', False)
    if not isinstance(as_list, bool):
        raise _err(path, f'{where}.as_list', f'expected true or false, got {as_list!r}')
    if keys is not None and key is not None:
        raise _err(path, where, 'give "key" or "keys", not both')
    if keys is None:
        keys = [key if key is not None else name]
    if isinstance(keys, str):
        keys = [keys]
    if not keys or not all(isinstance(k, str) and k for k in keys):
        raise _err(path, f'{where}.keys', f'expected a non-empty list of --set keys, got {keys!r}')
    unknown = sorted(set(raw) - AXIS_VALUE_KEYS)
    if unknown:
        raise _err(path, f'{where}.{unknown[0]}', 'unknown key (an axis has key/keys, as_list and one of: '
                   '{from, to, n}, values, uniform, normal, integers)')
    kinds = [k for k in ('values', 'uniform', 'normal', 'integers') if k in raw]
    if {'from', 'to', 'n'} & set(raw):
        kinds.append('grid')
    if len(kinds) != 1:
        raise _err(path, where, f'expected exactly one of {{from, to, n}}, values, uniform, normal, integers; '
                   f'got {", ".join(kinds) or "none"}')
    kind = kinds[0]
    if kind == 'grid':
        missing = [k for k in ('from', 'to', 'n') if k not in raw]
        if missing:
            raise _err(path, f'{where}.{missing[0]}', 'missing (a grid is {from, to, n})')
        lo, hi = _number(path, f'{where}.from', raw['from']), _number(path, f'{where}.to', raw['to'])
        n = raw['n']
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise _err(path, f'{where}.n', f'expected an integer >= 1, got {n!r}')
        if n == 1 and lo != hi:
            raise _err(path, f'{where}.n', f'n = 1 needs from = to (got {lo} .. {hi})')
        values = tuple(_round(v) for v in np.linspace(lo, hi, n))
        return Axis(name, tuple(keys), 'grid', values, as_list=as_list)
    if kind == 'values':
        values = raw['values']
        if not isinstance(values, (list, tuple)) or not values:
            raise _err(path, f'{where}.values', f'empty axis: expected at least one value, got {values!r}')
        if len({json.dumps(v, sort_keys=True) for v in values}) != len(values):
            raise _err(path, f'{where}.values', f'repeated values in {values!r}')
        if any(isinstance(v, (list, tuple)) for v in values):
            raise _err(path, f'{where}.values', 'values are scalars (as_list: true sets each as a one-element list)')
        return Axis(name, tuple(keys), 'list', tuple(_round(v) if isinstance(v, float) else v for v in values),
                    as_list=as_list)
    a, b = _pair(path, f'{where}.{kind}', raw[kind])
    if kind == 'uniform' and not a < b:
        raise _err(path, f'{where}.uniform', f'expected a < b, got [{a:g}, {b:g}]')
    if kind == 'normal' and not b > 0.0:
        raise _err(path, f'{where}.normal', f'expected [mean, sd] with sd > 0, got [{a:g}, {b:g}]')
    if kind == 'integers' and (a != int(a) or b != int(b) or a > b):
        raise _err(path, f'{where}.integers', f'expected integers low <= high, got [{a:g}, {b:g}]')
    return Axis(name, tuple(keys), kind, params=(a, b), as_list=as_list)


def _report(path: Path, raw: Any, axes: Sequence[Axis]) -> ReportSpec:
    if raw is None:
        return ReportSpec()
    if not isinstance(raw, Mapping):
        raise _err(path, 'report', f'expected a mapping, got {raw!r}')
    unknown = sorted(set(raw) - REPORT_KEYS)
    if unknown:
        raise _err(path, f'report.{unknown[0]}', f'unknown key (known: {", ".join(sorted(REPORT_KEYS))})')
    names = [a.name for a in axes]
    grid = [a.name for a in axes if not a.random]
    for k in ('x', 'y'):
        if raw.get(k) is not None and raw[k] not in grid:
            raise _err(path, f'report.{k}', f'"{raw[k]}" is not a grid or list axis (axes: {", ".join(grid)})')
    marks = []
    for i, m in enumerate(raw.get('marks') or []):
        if not isinstance(m, Mapping) or not isinstance(m.get('label'), str) or not isinstance(m.get('at'), Mapping):
            raise _err(path, f'report.marks[{i}]', 'expected {label: TEXT, at: {AXIS: VALUE, ...}}')
        for name, v in m['at'].items():
            if name not in names:
                raise _err(path, f'report.marks[{i}].at.{name}', f'unknown axis (axes: {", ".join(names)})')
            _number(path, f'report.marks[{i}].at.{name}', v)
        marks.append(Mark(m['label'], {k: float(v) for k, v in m['at'].items()}))
    worst = raw.get('worst', 5)
    if isinstance(worst, bool) or not isinstance(worst, int) or worst < 0:
        raise _err(path, 'report.worst', f'expected an integer >= 0, got {worst!r}')
    bound = raw.get('bound', False)
    if not isinstance(bound, bool):
        raise _err(path, 'report.bound', f'expected true or false, got {bound!r}')
    return ReportSpec(raw.get('x'), raw.get('y'), bound, tuple(marks), worst, _bounds(path, raw.get('bounds')))


def _bounds(path: Path, raw: Any) -> tuple[MetricBound, ...]:
    """``report.bounds``: ``{COLUMN: {min|max|above|below: NUMBER}, ...}``."""
    if raw is None:
        return ()
    if not isinstance(raw, Mapping):
        raise _err(path, 'report.bounds', f'expected a mapping {{COLUMN: {{min|max|above|below: N}}}}, got {raw!r}')
    out = []
    for column, limits in raw.items():
        where = f'report.bounds.{column}'
        if not isinstance(limits, Mapping) or not limits:
            raise _err(path, where, f'expected {{min|max|above|below: N}}, got {limits!r}')
        for kind, value in limits.items():
            if kind not in BOUND_KINDS:
                raise _err(path, f'{where}.{kind}', f'unknown bound (known: {", ".join(BOUND_KINDS)})')
            out.append(MetricBound(str(column), kind, _number(path, f'{where}.{kind}', value)))
    return tuple(out)


def resolve_base(spec_path: Path, base: str) -> Path:
    """The base scenario: relative to the spec's file, else a file of the package's config/."""
    for candidate in (spec_path.parent / base, Path(base)):
        if candidate.is_file():
            return candidate.resolve()
    packaged = resources.config_path(base)
    if Path(packaged).is_file():
        return Path(packaged).resolve()
    raise _err(spec_path, 'base', f'scenario file "{base}" not found (relative to the spec, or in config/)')


def parse_spec(path: str | Path, raw: Any) -> SweepSpec:
    """The spec from its YAML content (structure only; :func:`check_spec` checks it against the base)."""
    path = Path(path)
    if not isinstance(raw, Mapping):
        raise SpecError(f'{path}: expected a mapping with base and axes, got {type(raw).__name__}')
    unknown = sorted(set(raw) - SPEC_KEYS)
    if unknown:
        close = difflib.get_close_matches(unknown[0], SPEC_KEYS, n=1)
        hint = f' (did you mean {close[0]}?)' if close else ''
        raise _err(path, unknown[0], f'unknown key{hint} (known: {", ".join(sorted(SPEC_KEYS))})')
    if not isinstance(raw.get('base'), str):
        raise _err(path, 'base', 'required: the base scenario file, e.g. base: case1_stabilization.yaml')
    base = resolve_base(path, raw['base'])
    axes_raw = raw.get('axes')
    if not isinstance(axes_raw, Mapping) or not axes_raw:
        raise _err(path, 'axes', 'required: a mapping of at least one axis (name: values)')
    axes = tuple(_axis(path, str(name), value) for name, value in axes_raw.items())
    keys = [k for a in axes for k in a.keys]
    repeated = sorted({k for k in keys if keys.count(k) > 1})
    if repeated:
        raise _err(path, 'axes', f'key "{repeated[0]}" is set by more than one axis')
    fixed = raw.get('set') or []
    if not isinstance(fixed, list) or not all(isinstance(s, str) for s in fixed):
        raise _err(path, 'set', f'expected a list of KEY=VALUE strings, got {fixed!r}')
    duration = raw.get('duration')
    if duration is not None and _number(path, 'duration', duration) <= 0.0:
        raise _err(path, 'duration', f'must be > 0, got {duration}')
    time_limit = raw.get('time_limit_s', DEFAULT_TIME_LIMIT_S)
    if _number(path, 'time_limit_s', time_limit) <= 0.0:
        raise _err(path, 'time_limit_s', f'must be > 0, got {time_limit}')
    seed, samples = raw.get('seed', 0), raw.get('samples', 1)
    for name, v, lo in (('seed', seed, 0), ('samples', samples, 1)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise _err(path, name, f'expected an integer >= {lo}, got {v!r}')
    if samples > 1 and not any(a.random for a in axes):
        raise _err(path, 'samples', f'{samples} samples but no random axis (uniform, normal, integers) to draw')
    return SweepSpec(path=path, base=base, axes=axes, fixed=tuple(fixed),
                     duration=None if duration is None else float(duration), time_limit_s=float(time_limit),
                     seed=seed, samples=samples, description=str(raw.get('description', '')).strip(),
                     report=_report(path, raw.get('report'), axes))


def check_spec(spec: SweepSpec, cases: Sequence[Case] | None = None) -> None:
    """Every key known to the base scenario and every value valid (SpecError).

    Checking each of N cases builds N effective scenarios (~30 ms each); the values are checked one
    axis at a time instead: every value of a grid or list axis, the smallest and largest draw of a
    random axis, each with the other axes at the first case's values.  Two values valid alone but not
    together would fail in their case, as a row with its error."""
    from piperack.launch.inprocess import effective_scenario  # the node modules: only when checking

    base = scn.load_scenario(spec.base)
    for i, text in enumerate(spec.fixed):
        try:
            scn.apply_overrides(base, [text])
        except ConfigError as exc:
            raise _err(spec.path, f'set[{i}]', str(exc)) from None
    for axis in spec.axes:
        for key in axis.keys:
            try:
                scn.apply_overrides(base, [f'{key}=0'])
            except ConfigError as exc:
                raise _err(spec.path, f'axes.{axis.name}', str(exc)) from None
    cases = list(cases if cases is not None else spec.cases())
    first = cases[0].values
    for axis in spec.axes:
        seen = [c.values[axis.name] for c in cases]
        values = (min(seen), max(seen)) if axis.random else tuple(dict.fromkeys(map(_format, seen)))
        for value in values:
            value = yaml.safe_load(value) if isinstance(value, str) else value
            trial = {**first, axis.name: value}
            try:
                effective_scenario(spec.base, list(spec.assignments(trial)))
            except ConfigError as exc:
                raise _err(spec.path, f'axes.{axis.name}', f'value {value!r}: {exc}') from None


def load_spec(path: str | Path, check: bool = True) -> SweepSpec:
    """Read, parse and (``check``) validate a spec file against its base scenario."""
    path = Path(path)
    spec = parse_spec(path, config.read_yaml(path, 'no such spec file', SpecError))
    if check:
        check_spec(spec)
    return spec
