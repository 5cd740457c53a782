"""`piperack bench [NAME ...] [--quick] [--out FILE.json]`: run the benchmarks, print and write JSON.

Each benchmark module exposes ``run(quick: bool) -> dict``; timings are medians and p99 with a
reference measured in the same run, reported as ratios because these machines are shared and noisy.
"""
from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path

from piperack.bench.timing import machine

BENCHMARKS: dict[str, str] = {
    'model': 'piperack.bench.model_bench',
    'mpc': 'piperack.bench.mpc_bench',
    'controller': 'piperack.bench.controller_bench',
    'plant': 'piperack.bench.plant_bench',
    'recorder': 'piperack.bench.recorder_bench',
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='piperack bench', description=__doc__.splitlines()[0])
    parser.add_argument('names', nargs='*', help=f'benchmarks to run (default all: {", ".join(BENCHMARKS)})')
    parser.add_argument('--quick', action='store_true', help='fewer repeats')
    parser.add_argument('--out', type=Path, help='write the JSON here')
    args = parser.parse_args(argv)
    unknown = sorted(set(args.names) - set(BENCHMARKS))
    if unknown:
        parser.error(f'unknown benchmark(s) {unknown}; known: {sorted(BENCHMARKS)}')
    results = {'machine': machine(), 'quick': args.quick, 'results': {}}
    for name in args.names or list(BENCHMARKS):
        print(f'bench: {name} ...', file=sys.stderr)
        results['results'][name] = importlib.import_module(BENCHMARKS[name]).run(args.quick)
    text = json.dumps(results, indent=2)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + '\n')
    print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
