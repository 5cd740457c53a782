"""Timing helpers shared by the benchmarks: percentiles in microseconds and the machine description."""
from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Callable

import numpy as np


def time_calls(fn: Callable[[], object], repeats: int, warmup: int = 20) -> np.ndarray:
    """Wall time of each of ``repeats`` calls of ``fn`` [s], after ``warmup`` untimed calls."""
    for _ in range(warmup):
        fn()
    out = np.empty(repeats)
    clock = time.perf_counter
    for i in range(repeats):
        t0 = clock()
        fn()
        out[i] = clock() - t0
    return out


def stats_us(samples_s: np.ndarray) -> dict[str, float]:
    """Median, p99 and mean of samples given in seconds, in microseconds."""
    us = np.asarray(samples_s) * 1e6
    return {'median_us': float(np.median(us)), 'p99_us': float(np.percentile(us, 99)),
            'mean_us': float(us.mean()), 'n': int(us.size)}


def _proc_field(path: str, key: str) -> str | None:
    """The value of ``key:`` in a /proc file (Linux), or None elsewhere."""
    try:
        with open(path) as f:
            for line in f:
                if line.startswith(key):
                    return line.split(':', 1)[1].strip()
    except OSError:
        return None
    return None


def machine() -> dict[str, object]:
    """What the figures were measured on, with the load average at the time (the machines are shared)."""
    memory = _proc_field('/proc/meminfo', 'MemTotal')
    return {'python': platform.python_version(), 'machine': platform.machine(),
            'processor': _proc_field('/proc/cpuinfo', 'model name') or platform.processor() or platform.machine(),
            'cpus': os.cpu_count(), 'memory_gb': round(int(memory.split()[0]) / 2 ** 20, 1) if memory else None,
            'system': f'{platform.system()} {platform.release()}',
            'load_average_1min': os.getloadavg()[0] if hasattr(os, 'getloadavg') else None}


def bench_parser(prog: str, doc: str) -> argparse.ArgumentParser:
    """The options every benchmark module shares: ``[--quick] [--out FILE.json]``."""
    parser = argparse.ArgumentParser(prog=prog, description=doc.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer repeats')
    parser.add_argument('--out', type=Path, help='also write the JSON here')
    return parser


def emit(result: dict, out: Path | None) -> int:
    """Print a benchmark's result as JSON, and write it to ``out`` too when given; exit status 0."""
    text = json.dumps(result, indent=2)
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + '\n')
    print(text)
    return 0


def bench_main(run: Callable[[bool], dict], prog: str, doc: str, argv: list[str] | None = None) -> int:
    """The command line every benchmark module shares: ``[--quick] [--out FILE.json]``, JSON printed."""
    args = bench_parser(prog, doc).parse_args(argv)
    return emit(run(args.quick), args.out)
