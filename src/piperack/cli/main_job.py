"""The main job of `make run`: the paper's Case 2 end to end, distributed, lockstep, headless.

Runs ``config/case2_inspection.yaml`` with ``piperack run`` (every node its own process over DDS, the
plant in lockstep), prints progress as plain lines and the results table next to the paper's numbers,
and leaves RUN_DIR/summary.json.  Exit status: that of the run (0 when the scenario ran to its end).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from piperack import resources
from piperack.cli.run_cmd import execute
from piperack.launch.run import RunOptions, progress_printer


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='piperack main', description=__doc__.splitlines()[0])
    ap.add_argument('--run-dir', type=Path, help='output directory (default: runs/<scenario>-<time>)')
    args = ap.parse_args(argv)
    scenario = resources.config_path('case2_inspection.yaml')
    print(f'piperack main: Case 2 (inspection with robustness test), lockstep, {scenario.name}', flush=True)
    return execute(RunOptions(scenario=scenario, mode='lockstep', run_dir=args.run_dir,
                              progress=progress_printer(sys.stdout, tty=False),
                              say=lambda s: print(s, flush=True)), 'piperack main')
