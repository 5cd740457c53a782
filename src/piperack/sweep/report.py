"""DIR/report.md of a sweep, with its figures in DIR/figures/.

- Two or more grid/list axes: heat maps over (x, y) (``report.x``/``report.y``, else the first two),
  one panel per value of the other axes: held / fell, then theta steady-state error, wheel slip and
  force RMSE where the runs have them; the spec's marks (the paper's cases) and, with ``report.bound``,
  the torque-box bound of :mod:`piperack.sweep.bound` and the MPC's 20 deg state bound.
- One grid/list axis: curves over it, the share held with its Wilson 95 % band and each metric's mean
  with a 95 % band (normal approximation) when a value has several runs.
- Random axes (Monte Carlo): the share held with its Wilson 95 % interval, overall and per grid point,
  each random input against the largest |theta|, and the worst cases each with the ``piperack run``
  command that reproduces it.
"""
from __future__ import annotations

import fnmatch
import itertools
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pyarrow as pa

from piperack.sweep.case import STATUS_OK, STATUS_REFUSED
from piperack.sweep.spec import Axis, MetricBound, SweepSpec

FIGURES = 'figures'
Z95 = 1.959963984540054
WHEEL_KEY = 'plant.wheel_torque_limit'
# Metric maps after held / fell: (column, label); force RMSE columns are added when present.
MAP_METRICS = (('theta_ss_error_rad', 'theta steady-state error [rad]'),
               ('max_wheel_slip_mps', 'max wheel slip [m/s]'))
CURVE_METRICS = MAP_METRICS + (('theta_max_abs_rad', 'max |theta| [rad]'),)


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default); (nan, nan) for n = 0."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


HELD, REFUSED, FAILED, ERROR = 'held', 'refused', 'failed', 'error'
# The verdict map's colours, by code: failed, refused before the start, held.
VERDICT_CODES = {FAILED: 0.0, REFUSED: 1.0, HELD: 2.0}
VERDICT_COLOURS = ('#d7301f', '#bdbdbd', '#1a9850')
REFUSALS_LISTED = 15   # constraints listed under 'Refused: what binds'


def bound_columns(bounds: Sequence[MetricBound], columns: Sequence[str]) -> list[tuple[MetricBound, str]]:
    """(bound, column) for every column of the table a bound's column or pattern names."""
    return [(b, c) for b in bounds for c in columns if fnmatch.fnmatchcase(c, b.column)]


def binding_of(error: str | None) -> str:
    """What binds in a refusal's line: its 'binding at ...' part, else the line after the start angle."""
    text = str(error or '')
    found = re.search(r'binding at [0-9.]+ s: (.*?)(?:; it may be freed by|$)', text)
    if found:
        return found.group(1)
    return re.sub(r'^.*?infeasible from theta_0 = [-0-9.]+ rad: ', '', text).split('; it may be freed by')[0]


@dataclass(frozen=True)
class Rows:
    """The table as columns of Python values, with the derived 'held' (ran to its end without a fall and
    within the spec's metric bounds), 'verdict' (held, refused before the start, failed: started, then fell
    or broke a bound, error: the run raised) and 'why' (the binding constraint, the fall, the bounds broken)."""

    columns: dict[str, list[Any]]

    @classmethod
    def of(cls, table: pa.Table, bounds: Sequence[MetricBound] = ()) -> 'Rows':
        cols = {name: table.column(name).to_pylist() for name in table.column_names}
        n = table.num_rows
        status = cols.get('status', [None] * n)
        fell = cols.get('fell', [None] * n)
        checked = bound_columns(bounds, table.column_names)
        verdict, why = [], []
        for k in range(n):
            if status[k] == STATUS_REFUSED:
                verdict.append(REFUSED)
                why.append(binding_of(cols['error'][k]))
            elif status[k] != STATUS_OK:
                verdict.append(ERROR)
                why.append(str(cols.get('error', [None] * n)[k]))
            else:
                broken = [f'{c} = {cols[c][k]:.4g} (bound: {b.text.split(" ", 1)[1]})' for b, c in checked
                          if isinstance(cols[c][k], (int, float)) and b.broken(float(cols[c][k]))]
                if fell[k] is not False:
                    broken.insert(0, f'fell ({cols.get("fall_reason", [None] * n)[k]})')
                verdict.append(FAILED if broken else HELD)
                why.append('; '.join(broken))
        cols['verdict'], cols['why'] = verdict, why
        cols['held'] = [v == HELD for v in verdict]
        return cls(cols)

    def __len__(self) -> int:
        return len(self.columns.get('case', []))

    def get(self, name: str) -> list[Any]:
        return self.columns.get(name, [None] * len(self))

    def numeric(self, name: str) -> np.ndarray:
        return np.array([np.nan if v is None else float(v) for v in self.get(name)], dtype=float)

    def has(self, name: str) -> bool:
        return any(v is not None for v in self.get(name))


def reproduce_command(spec: SweepSpec, set_text: str) -> str:
    """The ``piperack run`` command of one case (the base scenario relative to the working directory
    when it is below it)."""
    try:
        base = os.path.relpath(spec.base)
        base = base if not base.startswith('..') else str(spec.base)
    except ValueError:
        base = str(spec.base)
    return f'piperack run {base} {set_text}'.strip()


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f'{v:.4g}'
    return str(v)


def _panels(spec: SweepSpec, x: Axis, y: Axis | None) -> list[dict[str, Any]]:
    others = [a for a in spec.grid_axes if a is not x and a is not y]
    return [dict(zip((a.name for a in others), combo)) for combo in itertools.product(*(a.values for a in others))]


def _select(rows: Rows, where: dict[str, Any]) -> np.ndarray:
    mask = np.ones(len(rows), dtype=bool)
    for name, value in where.items():
        mask &= np.array([v == value for v in rows.get(name)])
    return mask


def _title(where: dict[str, Any]) -> str:
    return ', '.join(f'{k} = {_fmt(v)}' for k, v in where.items()) or 'all cases'


def _wrapped_title(where: dict[str, Any]) -> str:
    """A panel's title, two values a line (long axis names would run into the next panel)."""
    parts = [f'{k} = {_fmt(v)}' for k, v in where.items()] or ['all cases']
    return '\n'.join(', '.join(parts[i:i + 2]) for i in range(0, len(parts), 2))


def _wheel_limit(spec: SweepSpec, where: dict[str, Any]) -> float | None:
    """The wheel torque limit of a panel: its axis value, else the base scenario's."""
    for axis in spec.axes:
        if WHEEL_KEY in axis.keys and axis.name in where:
            return float(where[axis.name])
    for text in spec.fixed:
        if text.startswith(WHEEL_KEY + '='):
            return float(text.split('=', 1)[1])
    from piperack.launch.inprocess import effective_scenario
    _, built = effective_scenario(spec.base)
    return float(built['plant_node']['plant'].wheel_torque_limit)


def _edges(values: Sequence[float]) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def _grid(rows: Rows, mask: np.ndarray, x: Axis, y: Axis, value: np.ndarray) -> np.ndarray:
    """Mean of ``value`` per (y, x) cell over the rows in ``mask`` (NaN where none)."""
    xs, ys = rows.get(x.name), rows.get(y.name)
    out = np.full((len(y.values), len(x.values)), np.nan)
    xi = {v: i for i, v in enumerate(x.values)}
    yi = {v: i for i, v in enumerate(y.values)}
    acc: dict[tuple[int, int], list[float]] = {}
    for k in np.flatnonzero(mask):
        if np.isfinite(value[k]):
            acc.setdefault((yi[ys[k]], xi[xs[k]]), []).append(value[k])
    for (i, j), vals in acc.items():
        out[i, j] = float(np.mean(vals))
    return out


def heat_maps(spec: SweepSpec, rows: Rows, figdir: Path) -> list[tuple[str, Path]]:
    """One figure per metric, one panel per combination of the other axes."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    grid = spec.grid_axes
    x = next(a for a in grid if a.name == spec.report.x) if spec.report.x else grid[0]
    y = next(a for a in grid if a.name == spec.report.y) if spec.report.y else next(a for a in grid if a is not x)
    panels = _panels(spec, x, y)
    verdicts = verdict_mode(spec, rows)
    first = ('verdict', VERDICT_LABEL) if verdicts else ('held', 'held (1) / fell or failed (0)')
    metrics = [first] + [(c, label) for c, label in MAP_METRICS if rows.has(c)]
    metrics += [(c, f'force RMSE on the {c.rsplit("_", 1)[1]} N plateau [N]') for c in rows.columns
                if c.startswith('force_rmse_N_') and rows.has(c)]
    metrics += [(c, c) for c in dict.fromkeys(c for _, c in bound_columns(spec.report.bounds, list(rows.columns)))
                if c not in dict(metrics) and rows.has(c)]
    held = np.array(rows.get('held'), dtype=float)
    # A fallen run's numbers measure the fall: the maps show them for the held runs only (with bounds,
    # for every run that started and did not fall: a failed run's clearance and force error are why).
    shown = held if not verdicts else np.array([s == STATUS_OK and f is False for s, f in
                                                zip(rows.get('status'), rows.get('fell'))], dtype=float)
    out = []
    xe, ye = _edges(x.values), _edges(y.values)
    for column, label in metrics:
        if column == 'verdict':
            values = np.array([VERDICT_CODES.get(v, np.nan) for v in rows.get('verdict')])
        else:
            values = held if column == 'held' else np.where(shown > 0.5, rows.numeric(column), np.nan)
        ncol = min(3, len(panels))
        nrow = math.ceil(len(panels) / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.5 * nrow), squeeze=False,
                                 constrained_layout=True)
        finite = values[np.isfinite(values)]
        vmin, vmax = (0.0, 1.0) if column == 'held' or finite.size == 0 else (float(finite.min()), float(finite.max()))
        cmap = ListedColormap(['#d7301f', '#1a9850']) if column == 'held' else 'viridis'
        if column == 'verdict':
            vmin, vmax, cmap = 0.0, 2.0, ListedColormap(list(VERDICT_COLOURS))
        mesh = None
        for ax, where in zip(axes.flat, panels):
            cells = _grid(rows, _select(rows, where), x, y, values)
            if column == 'held' and spec.monte_carlo:
                cmap = 'RdYlGn'
            mesh = ax.pcolormesh(xe, ye, cells, cmap=cmap, vmin=vmin, vmax=vmax, shading='flat')
            if spec.report.bound:
                _draw_bound(ax, spec, where, x, y)
            for mark in spec.report.marks:
                if all(mark.at.get(k, v) == v for k, v in where.items()) and x.name in mark.at and y.name in mark.at:
                    ax.plot(mark.at[x.name], mark.at[y.name], marker='*', ms=14, mfc='white', mec='black')
                    ax.annotate(mark.label, (mark.at[x.name], mark.at[y.name]), xytext=(6, 6),
                                textcoords='offset points', fontsize=8,
                                bbox=dict(boxstyle='round', fc='white', alpha=0.8))
            ax.set_xlabel(x.name)
            ax.set_ylabel(y.name)
            ax.set_title(_wrapped_title(where), fontsize=8)
        for ax in list(axes.flat)[len(panels):]:
            ax.set_visible(False)
        if mesh is not None:
            shown_as = 'runs that started and did not fall' if verdicts else 'held runs'
            bar = fig.colorbar(mesh, ax=axes, label=label if column in ('held', 'verdict') else f'{label}, {shown_as}',
                               shrink=0.8)
            if column == 'verdict':
                bar.set_ticks([1 / 3, 1.0, 5 / 3], labels=['failed', 'refused', 'held'])
        path = figdir / f'map_{column}.png'
        fig.savefig(path, dpi=110)
        plt.close(fig)
        out.append((label, path))
    return out


VERDICT_LABEL = 'held / refused before the start / failed (started, then fell or broke a bound)'


def verdict_mode(spec: SweepSpec, rows: Rows) -> bool:
    """Whether the report tells held / refused / failed apart: the spec has metric bounds, or a case
    was refused before the start."""
    return bool(spec.report.bounds) or REFUSED in rows.get('verdict')


def refusals(rows: Rows) -> list[str]:
    """What binds in the refused cases: each constraint with the number of refusals it is part of."""
    counts: dict[str, int] = {}
    for verdict, why, error in zip(rows.get('verdict'), rows.get('why'), rows.get('error')):
        if verdict != REFUSED:
            continue
        if 'binding at' in str(error):   # the whole-arm reference's list of binding constraints
            items = [part.strip() for part in str(why).split(', ') if part.strip()]
        else:                            # one reason (no plan; the pressing): its first two clauses
            items = [': '.join(str(why).split(': ')[:2])]
        for item in dict.fromkeys(items):
            counts[item] = counts.get(item, 0) + 1
    if not counts:
        return []
    n = rows.get('verdict').count(REFUSED)
    ranked = sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))
    lines = [f'What binds in the {n} refused cases (a case may name several; the {REFUSALS_LISTED} most '
             f'frequent of the {len(ranked)} named):', '', '| constraint | refused cases |', '| --- | --- |']
    return lines + [f'| {item} | {k} |' for item, k in ranked[:REFUSALS_LISTED]]


def case_table(spec: SweepSpec, rows: Rows) -> list[str]:
    """One line per case: the axes, the verdict, the largest force RMSE and the smallest arm-pipe distance
    of a run that started, and why it was refused or failed."""
    rmse_columns = [c for c in rows.columns if c.startswith('force_rmse_N_')]
    head = ['case', *(a.name for a in spec.axes), 'verdict', 'max force RMSE [N]', 'min arm-pipe distance [m]',
            'why (refused: what binds; failed: the bounds broken)']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + ' --- |' * len(head)]
    started = [s == STATUS_OK for s in rows.get('status')]
    for k in range(len(rows)):
        rmse = [rows.numeric(c)[k] for c in rmse_columns]
        rmse = [v for v in rmse if np.isfinite(v)]
        clearance = rows.numeric('min_obstacle_distance_m')[k]
        cells = [str(rows.get('case')[k]), *(_fmt(rows.get(a.name)[k]) for a in spec.axes), rows.get('verdict')[k],
                 f'{max(rmse):.3f}' if started[k] and rmse else '-',
                 f'{clearance:.4f}' if started[k] and np.isfinite(clearance) else '-',
                 str(rows.get('why')[k]).replace('|', '/')]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return lines


def _draw_bound(ax, spec: SweepSpec, where: dict[str, Any], x: Axis, y: Axis) -> None:
    """The torque-box bound (solid) and the 20 deg state bound (dashed), when the map is over the
    initial (theta, theta_dot)."""
    from piperack.sweep import bound as bd

    keys_x, keys_y = set(x.keys), set(y.keys)
    if 'plant.initial_theta' not in keys_x or 'plant.initial_theta_dot' not in keys_y:
        return
    limit = _wheel_limit(spec, where)
    if limit is None:
        return
    b = bd.torque_bound(limit)
    th = np.linspace(min(x.values), max(x.values), 400)
    thd = np.linspace(min(y.values), max(y.values), 400)
    T, TD = np.meshgrid(th, thd)
    inside = b.recoverable(T, TD).astype(float)
    ax.contour(T, TD, inside, levels=[0.5], colors='white', linewidths=1.8)   # a halo: visible on both colours
    ax.contour(T, TD, inside, levels=[0.5], colors='black', linewidths=0.8)
    for s in (-1, 1):
        ax.axvline(s * bd.STATE_BOUND_RAD, color='black', ls='--', lw=0.8)


def curves(spec: SweepSpec, rows: Rows, figdir: Path) -> list[tuple[str, Path]]:
    """Curves over the single grid axis, one line per combination of the others (none here)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    x = spec.grid_axes[0]
    xs = np.array([float(v) for v in x.values])
    metrics = [(c, label) for c, label in CURVE_METRICS if rows.has(c)]
    fig, axes = plt.subplots(1 + len(metrics), 1, figsize=(6.5, 2.6 * (1 + len(metrics))), sharex=True,
                             constrained_layout=True)
    axes = np.atleast_1d(axes)
    held = np.array(rows.get('held'))
    share, lo, hi = [], [], []
    for v in x.values:
        m = _select(rows, {x.name: v})
        n, k = int(m.sum()), int(held[m].sum())
        share.append(k / n if n else np.nan)
        a, b = wilson(k, n)
        lo.append(a)
        hi.append(b)
    axes[0].plot(xs, share, 'o-', color='tab:green')
    axes[0].fill_between(xs, lo, hi, color='tab:green', alpha=0.25, label='Wilson 95 %')
    axes[0].set_ylabel('share held')
    axes[0].set_ylim(-0.05, 1.05)
    axes[0].legend(fontsize=8)
    ok = np.array([s == STATUS_OK for s in rows.get('status')])
    for ax, (column, label) in zip(axes[1:], metrics):
        values = rows.numeric(column)
        mean, band = [], []
        for v in x.values:
            vals = values[_select(rows, {x.name: v}) & ok]
            vals = vals[np.isfinite(vals)]
            mean.append(vals.mean() if vals.size else np.nan)
            band.append(Z95 * vals.std(ddof=1) / math.sqrt(vals.size) if vals.size > 1 else 0.0)
        mean, band = np.array(mean), np.array(band)
        ax.plot(xs, mean, 'o-')
        ax.fill_between(xs, mean - band, mean + band, alpha=0.25, label='mean, 95 % band')
        ax.set_ylabel(label, fontsize=8)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel(x.name)
    path = figdir / 'curves.png'
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [('curves over ' + x.name, path)]


def monte_carlo(spec: SweepSpec, rows: Rows, figdir: Path) -> tuple[list[str], list[tuple[str, Path]]]:
    """Success rates with Wilson intervals (lines of markdown) and the input-vs-outcome scatter."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    held = np.array(rows.get('held'))
    lines = ['| cases | held | share held | Wilson 95 % |', '| --- | --- | --- | --- |']
    groups: list[dict[str, Any]] = [{}]
    if spec.grid_axes:
        groups = [{}] + [dict(zip((a.name for a in spec.grid_axes), c))
                         for c in itertools.product(*(a.values for a in spec.grid_axes))]
        lines[0] = '| grid point | cases | held | share held | Wilson 95 % |'
        lines[1] = '| --- | --- | --- | --- | --- |'
    for where in groups:
        m = _select(rows, where)
        n, k = int(m.sum()), int(held[m].sum())
        a, b = wilson(k, n)
        share = f'{k / n:.3f}' if n else '-'
        cell = f'| {_title(where)} ' if spec.grid_axes else ''
        lines.append(f'{cell}| {n} | {k} | {share} | [{a:.3f}, {b:.3f}] |')
    figs = []
    random_axes = spec.random_axes
    if random_axes and rows.has('theta_max_abs_rad'):
        worst = rows.numeric('theta_max_abs_rad')
        fig, axes = plt.subplots(1, len(random_axes), figsize=(4.2 * len(random_axes), 3.4), squeeze=False,
                                 constrained_layout=True)
        for ax, axis in zip(axes.flat, random_axes):
            v = rows.numeric(axis.name)
            ax.scatter(v[held], worst[held], s=12, c='tab:green', label='held')
            ax.scatter(v[~held], worst[~held], s=16, c='tab:red', marker='x', label='fell / failed')
            ax.set_xlabel(axis.name)
            ax.set_ylabel('max |theta| [rad]')
        axes.flat[0].legend(fontsize=8)
        path = figdir / 'monte_carlo.png'
        fig.savefig(path, dpi=110)
        plt.close(fig)
        figs.append(('random inputs against the largest |theta|', path))
    return lines, figs


def worst_cases(spec: SweepSpec, rows: Rows, n: int) -> list[str]:
    """The ``n`` worst cases (failed, then fallen, then by largest |theta|) with their commands."""
    if n == 0 or len(rows) == 0:
        return []
    worst = np.nan_to_num(rows.numeric('theta_max_abs_rad'), nan=np.inf)
    held = rows.get('held')
    status = rows.get('status')
    order = sorted(range(len(rows)), key=lambda k: (status[k] == STATUS_OK, bool(held[k]), -worst[k]))[:n]
    lines = []
    for k in order:
        values = ', '.join(f'{a.name} = {_fmt(rows.get(a.name)[k])}' for a in spec.axes)
        outcome = (f'{status[k]}: {rows.get("error")[k]}' if status[k] != STATUS_OK else
                   ('held' if held[k] else f'fell ({rows.get("fall_reason")[k]})'))
        lines += [f'- case {rows.get("case")[k]} ({values}): {outcome}, max |theta| = '
                  f'{_fmt(rows.get("theta_max_abs_rad")[k])} rad', '',
                  f'  `{reproduce_command(spec, rows.get("set")[k])}`', '']
    return lines


def write_report(spec: SweepSpec, table: pa.Table, out: Path) -> Path:
    """Write DIR/report.md and its figures; returns the report's path."""
    out = Path(out)
    figdir = out / FIGURES
    figdir.mkdir(parents=True, exist_ok=True)
    rows = Rows.of(table, spec.report.bounds)
    status = rows.get('status')
    n = len(rows)
    n_ok = sum(s == STATUS_OK for s in status)
    held = sum(rows.get('held'))
    refused = sum(s == STATUS_REFUSED for s in status)
    walls = rows.numeric('wall_s')
    lines = [f'# Sweep: {spec.path.name}', '']
    if spec.description:
        lines += [spec.description, '']
    axes_text = '; '.join(f'{a.name} ({", ".join(a.keys)}): ' + (
        f'{len(a.values)} values {_fmt(min(a.values))} .. {_fmt(max(a.values))}' if not a.random
        else f'{a.kind} {list(a.params)}') for a in spec.axes)
    lines += [f'Base scenario `{spec.base.name}`; axes: {axes_text}.'
              + (f' {spec.samples} Monte Carlo draws per grid point (seed {spec.seed}).' if spec.monte_carlo else ''),
              '',
              f'{n} cases: {held} held, {n_ok - held} fell, {n - n_ok - refused} failed '
              f'({sum(s == "timeout" for s in status)} over the time limit)'
              + (f', {refused} refused before the start' if refused else '') + '. '
              f'Case wall time: median {np.nanmedian(walls) if n else float("nan"):.2f} s, '
              f'sum {np.nansum(walls):.0f} s.', '']
    verdicts = verdict_mode(spec, rows)
    if verdicts:
        count = {v: rows.get('verdict').count(v) for v in (HELD, REFUSED, FAILED, ERROR)}
        bounds = '; '.join(b.text for b in spec.report.bounds)
        lines[-2] = (f'{n} cases: {count[HELD]} held, {count[REFUSED]} refused before the start, '
                     f'{count[FAILED]} failed (started, then fell or broke a bound), {count[ERROR]} errors '
                     f'({sum(s == "timeout" for s in status)} over the time limit). Held: ran to the end without a '
                     f'fall{f" and within {bounds}" if bounds else ""}. Case wall time: median '
                     f'{np.nanmedian(walls) if n else float("nan"):.2f} s, sum {np.nansum(walls):.0f} s.')
    figures: list[tuple[str, Path]] = []
    if spec.monte_carlo:
        k = int(sum(rows.get('held')))
        a, b = wilson(k, n)
        lines += ['## Success rate', '', f'Held in {k} of {n} cases: {k / max(n, 1):.3f}, '
                  f'Wilson 95 % interval [{a:.3f}, {b:.3f}].', '']
        table_lines, figs = monte_carlo(spec, rows, figdir)
        lines += table_lines + ['']
        figures += figs
    if len(spec.grid_axes) >= 2:
        figures += heat_maps(spec, rows, figdir)
    elif len(spec.grid_axes) == 1:
        figures += curves(spec, rows, figdir)
    if figures:
        lines += ['## Figures', '']
        if spec.report.bound:
            lines += ['White/black line: the bound of the wheels\' torque box (recoverable inside it, whatever '
                      'the controller); dashed: the MPC\'s |theta| <= 20 deg state bound.', '']
        for label, path in figures:
            lines += [f'### {label}', '', f'![{label}]({path.relative_to(out)})', '']
    if verdicts:
        lines += ['## Cases', ''] + case_table(spec, rows) + ['']
        why = refusals(rows)
        if why:
            lines += ['## Refused: what binds', ''] + why + ['']
    failed = [k for k in range(n) if status[k] not in (STATUS_OK, STATUS_REFUSED)]
    if failed:
        lines += ['## Failed cases', '', '| case | status | error |', '| --- | --- | --- |']
        lines += [f'| {rows.get("case")[k]} | {status[k]} | {str(rows.get("error")[k]).replace("|", "/")} |'
                  for k in failed] + ['']
    worst = worst_cases(spec, rows, spec.report.worst)
    if worst:
        lines += ['## Worst cases', '', 'Each reproduces with its command (every node its own process):', ''] + worst
    path = out / 'report.md'
    path.write_text('\n'.join(lines).rstrip() + '\n')
    return path
