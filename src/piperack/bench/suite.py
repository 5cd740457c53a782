"""`piperack bench [NAME ...] [--quick] [--out FILE.json] [--doc FILE.md]`: every benchmark, one JSON.

Each benchmark module exposes ``run(quick: bool) -> dict``; timings are medians and p99 with a
reference measured in the same run, reported as ratios because these machines are shared and noisy.
The suite prints the figures table (figure, ours, reference, ratio, target, met?) of
:mod:`piperack.bench.report`, writes the JSON (``--out``) and regenerates docs/PERFORMANCE.md from it
(``--doc``; ``--from-json FILE`` regenerates the table and the document without running anything).
A benchmark that raises is recorded under ``errors`` and the others still run.
"""
from __future__ import annotations

import argparse
import datetime
import importlib
import json
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from piperack.bench import report
from piperack.bench.timing import machine
from piperack.core.config import ConfigError, check_input_file

BENCHMARKS: dict[str, str] = {
    'model': 'piperack.bench.model_bench',
    'mpc': 'piperack.bench.mpc_bench',
    'controller': 'piperack.bench.controller_bench',
    'plant': 'piperack.bench.plant_bench',
    'recorder': 'piperack.bench.recorder_bench',
    'bridge': 'piperack.bench.bridge_bench',
    'system': 'piperack.bench.system_bench',
    'latency': 'piperack.bench.latency_bench',
    'cpu_budget': 'piperack.bench.cpu_budget_bench',
    'transport': 'piperack.bench.transport_bench',
    'scaling': 'piperack.bench.scaling_bench',
    'physics': 'piperack.bench.physics_bench',
    'profile': 'piperack.bench.profile_bench',
}


def run_suite(names: list[str], quick: bool) -> dict[str, Any]:
    """Run the named benchmarks (all when empty); the suite's JSON document (report.SCHEMA)."""
    suite: dict[str, Any] = {'schema': report.SCHEMA, 'machine': machine(), 'quick': quick,
                             'started': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
                             'elapsed_s': {}, 'results': {}, 'errors': {}}
    for name in names or list(BENCHMARKS):
        print(f'bench: {name} ...', file=sys.stderr, flush=True)
        t0 = time.monotonic()
        try:
            suite['results'][name] = importlib.import_module(BENCHMARKS[name]).run(quick)
        except Exception as exc:  # noqa: BLE001 -- one failing benchmark must not lose the others
            traceback.print_exc()
            suite['errors'][name] = f'{type(exc).__name__}: {exc}'
        suite['elapsed_s'][name] = time.monotonic() - t0
    suite['figures'] = report.figure_rows(suite)
    return suite


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='piperack bench', description=__doc__.splitlines()[0])
    parser.add_argument('names', nargs='*', help=f'benchmarks to run (default all: {", ".join(BENCHMARKS)})')
    parser.add_argument('--quick', action='store_true', help='fewer repeats, shorter runs (< 5 min in all)')
    parser.add_argument('--out', type=Path, help='write the JSON here')
    parser.add_argument('--doc', type=Path, help='regenerate this Markdown file (docs/PERFORMANCE.md) from the JSON')
    parser.add_argument('--from-json', type=Path, help='no benchmarks: read this suite JSON instead')
    parser.add_argument('--json', action='store_true', help='print the whole JSON, not only the table')
    args = parser.parse_args(argv)
    unknown = sorted(set(args.names) - set(BENCHMARKS))
    if unknown:
        parser.error(f'unknown benchmark(s) {unknown}; known: {sorted(BENCHMARKS)}')
    if args.from_json is not None:
        suite = read_suite(args.from_json)
        suite['figures'] = report.figure_rows(suite)
        source = args.from_json
    else:
        suite = run_suite(args.names, args.quick)
        source = args.out
    if args.out is not None and args.from_json is None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(suite, indent=2) + '\n')
    if args.json:
        print(json.dumps(suite, indent=2))
    print(report.text_table(suite['figures']))
    if args.doc is not None:
        shown = _relative(source) if source is not None else 'a run not written to a file (no --out)'
        args.doc.parent.mkdir(parents=True, exist_ok=True)
        args.doc.write_text(report.performance_md(suite, shown))
        print(f'wrote {args.doc}', file=sys.stderr)
    return 1 if suite.get('errors') else 0


def read_suite(path: Path) -> dict[str, Any]:
    """The suite JSON at ``path`` (``--from-json``); ConfigError naming it, in one line, when it is not a
    readable JSON file or not a suite document (an object of this :data:`report.SCHEMA` with its
    ``machine``, ``results`` and ``errors`` objects)."""
    try:
        suite = json.loads(check_input_file(path, '--from-json').read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f'--from-json {path}: not a benchmark suite (JSON): {exc}') from exc
    if not isinstance(suite, dict) or suite.get('schema') != report.SCHEMA:
        raise ConfigError(f'--from-json {path}: not a benchmark suite of schema {report.SCHEMA} '
                          '(`piperack bench --out FILE` writes one)')
    wrong = [key for key in ('machine', 'results', 'errors') if not isinstance(suite.get(key), dict)]
    if wrong:
        raise ConfigError(f'--from-json {path}: not a benchmark suite: {", ".join(wrong)} not a JSON object')
    return suite


def _relative(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return path.name


if __name__ == '__main__':
    sys.exit(main())
