"""Fixtures of the sweep tests: the tiny sweep's spec and its run on a local cluster."""
from __future__ import annotations

from pathlib import Path

import pytest

from sweep_support import TINY


@pytest.fixture(scope='session')
def tiny_spec(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp('spec') / 'tiny.yaml'
    path.write_text(TINY)
    return path


@pytest.fixture(scope='session')
def local_sweep(tiny_spec, tmp_path_factory):
    """The tiny sweep run once on a local cluster of 2 workers: (output dir, result)."""
    from piperack.sweep.runner import run_sweep
    from piperack.sweep.spec import load_spec

    out = tmp_path_factory.mktemp('local')
    return out, run_sweep(load_spec(tiny_spec), out, workers=2)
