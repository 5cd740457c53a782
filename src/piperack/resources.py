"""Locate the package's data (config/, urdf/) in a source checkout or an ament install."""
from __future__ import annotations

import os
import sys
from pathlib import Path

PACKAGE = 'piperack'
_SOURCE_ROOT = Path(__file__).resolve().parents[2]


def share_dir() -> Path:
    """The directory holding config/ and urdf/.

    A source checkout (``pip install -e .``) uses the repository itself; an ament install
    (``colcon build``) uses ``<prefix>/share/piperack`` from AMENT_PREFIX_PATH or the interpreter prefix.
    """
    if (_SOURCE_ROOT / 'config').is_dir() and (_SOURCE_ROOT / 'package.xml').is_file():
        return _SOURCE_ROOT
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    for prefix in prefixes:
        candidate = Path(prefix) / 'share' / PACKAGE
        if (candidate / 'config').is_dir():
            return candidate
    raise FileNotFoundError(f'{PACKAGE}: cannot find its share directory (config/, urdf/) in the source '
                            f'tree or under AMENT_PREFIX_PATH')


def config_path(name: str) -> Path:
    return share_dir() / 'config' / name


def urdf_dir() -> Path:
    return share_dir() / 'urdf'


def robot_urdf_path() -> Path:
    return urdf_dir() / 'piperack.urdf'


def rack_urdf_path() -> Path:
    return urdf_dir() / 'pipe_rack.urdf'
