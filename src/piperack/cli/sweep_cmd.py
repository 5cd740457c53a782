"""`piperack sweep SPEC.yaml --out DIR`: many seeded in-process runs of a scenario on Dask (docs/SWEEP.md)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from piperack.core.config import ConfigError, check_output_dir

EXIT_CONFIG = 2


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog='piperack sweep', description=__doc__.splitlines()[0])
    ap.add_argument('spec', type=Path, help='sweep spec (YAML), e.g. config/sweeps/case1_region.yaml')
    ap.add_argument('--out', type=Path, required=True, help='output directory: results.parquet, report.md')
    ap.add_argument('--workers', type=int, default=2, help='local worker processes (default 2; ignored with '
                    '--address)')
    ap.add_argument('--address', metavar='SCHEDULER', help='run on an existing Dask scheduler, e.g. '
                    'tcp://host:8786 (started with `dask scheduler`, workers with `dask worker`)')
    ap.add_argument('--resume', action='store_true', help='keep the finished cases in --out, run the rest')
    ap.add_argument('--csv', action='store_true', help='also write results.csv')
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.workers < 1:
        print('piperack sweep: --workers must be >= 1', file=sys.stderr)
        return EXIT_CONFIG
    from piperack.sweep.runner import run_sweep
    from piperack.sweep.spec import load_spec
    try:
        check_output_dir(args.out, '--out')
        spec = load_spec(args.spec)
        result = run_sweep(spec, args.out, workers=args.workers, address=args.address, resume=args.resume,
                           csv=args.csv)
    except ConfigError as exc:
        print(f'piperack sweep: {exc}', file=sys.stderr)
        return EXIT_CONFIG
    table = result.table
    status = table.column('status').to_pylist() if table.num_rows else []
    refused = sum(s == 'refused' for s in status)
    failed = sum(s not in ('ok', 'refused') for s in status)
    print(f'sweep: {table.num_rows} cases ({result.ran} run now, {result.skipped} from before) in '
          f'{result.wall_s:.0f} s; {failed} failed' + (f', {refused} refused before the start' if refused else ''))
    print(f'results: {args.out / "results.parquet"}')
    print(f'report: {result.report}')
    return 0
