"""Timing helpers shared by the benchmarks: percentiles in microseconds and the machine description."""
from __future__ import annotations

import os
import platform
import time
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


def machine() -> dict[str, object]:
    return {'python': platform.python_version(), 'machine': platform.machine(),
            'processor': platform.processor() or platform.machine(), 'cpus': os.cpu_count(),
            'system': f'{platform.system()} {platform.release()}'}
