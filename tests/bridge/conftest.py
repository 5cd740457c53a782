"""Fixtures of the bridge tests."""
from __future__ import annotations

from pathlib import Path
from typing import Iterator

import pytest

from bridge_helpers import Processes


@pytest.fixture
def processes(tmp_path: Path) -> Iterator[Processes]:
    procs = Processes(tmp_path)
    try:
        yield procs
    finally:
        procs.close()


@pytest.fixture(scope='module')
def module_processes(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Processes]:
    procs = Processes(tmp_path_factory.mktemp('processes'))
    try:
        yield procs
    finally:
        procs.close()
