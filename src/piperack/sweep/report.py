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

import itertools
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pyarrow as pa

from piperack.sweep.case import STATUS_OK
from piperack.sweep.spec import Axis, SweepSpec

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


@dataclass(frozen=True)
class Rows:
    """The table as columns of Python values, with the derived 'held' (ran to its end without a fall)."""

    columns: dict[str, list[Any]]

    @classmethod
    def of(cls, table: pa.Table) -> 'Rows':
        cols = {name: table.column(name).to_pylist() for name in table.column_names}
        n = table.num_rows
        status = cols.get('status', [None] * n)
        fell = cols.get('fell', [None] * n)
        cols['held'] = [s == STATUS_OK and f is False for s, f in zip(status, fell)]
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
    metrics = [('held', 'held (1) / fell or failed (0)')] + [
        (c, label) for c, label in MAP_METRICS if rows.has(c)]
    metrics += [(c, f'force RMSE on the {c.rsplit("_", 1)[1]} N plateau [N]') for c in rows.columns
                if c.startswith('force_rmse_N_') and rows.has(c)]
    held = np.array(rows.get('held'), dtype=float)
    out = []
    xe, ye = _edges(x.values), _edges(y.values)
    for column, label in metrics:
        # A fallen run's error and slip measure the fall: the maps show them for the held runs only.
        values = held if column == 'held' else np.where(held > 0.5, rows.numeric(column), np.nan)
        ncol = min(3, len(panels))
        nrow = math.ceil(len(panels) / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 3.9 * nrow), squeeze=False,
                                 constrained_layout=True)
        finite = values[np.isfinite(values)]
        vmin, vmax = (0.0, 1.0) if column == 'held' or finite.size == 0 else (float(finite.min()), float(finite.max()))
        cmap = ListedColormap(['#d7301f', '#1a9850']) if column == 'held' else 'viridis'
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
            ax.set_title(_title(where), fontsize=9)
        for ax in list(axes.flat)[len(panels):]:
            ax.set_visible(False)
        if mesh is not None:
            fig.colorbar(mesh, ax=axes, label=label if column == 'held' else f'{label}, held runs', shrink=0.8)
        path = figdir / f'map_{column}.png'
        fig.savefig(path, dpi=110)
        plt.close(fig)
        out.append((label, path))
    return out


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
    rows = Rows.of(table)
    status = rows.get('status')
    n = len(rows)
    n_ok = sum(s == STATUS_OK for s in status)
    held = sum(rows.get('held'))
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
              f'{n} cases: {held} held, {n_ok - held} fell, {n - n_ok} failed '
              f'({sum(s == "timeout" for s in status)} over the time limit). '
              f'Case wall time: median {np.nanmedian(walls) if n else float("nan"):.2f} s, '
              f'sum {np.nansum(walls):.0f} s.', '']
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
    failed = [k for k in range(n) if status[k] != STATUS_OK]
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
