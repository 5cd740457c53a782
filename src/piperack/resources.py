"""Locate the package's data (config/, urdf/) in a source checkout or an ament install, and a run's world."""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass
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


DESCRIPTION_FILE = 'robot.yaml'
ROBOT_URDF_FILE = 'piperack.urdf'
RACK_URDF_FILE = 'pipe_rack.urdf'
ARM_REFERENCE_FILE = 'arm_reference.npz'


@dataclass(frozen=True)
class WorldFiles:
    """The files of one world: the description (robot and rack) and the two URDFs generated from it.

    ``arm_reference``: where the run's whole-arm reference is cached (None: not cached).
    """

    description: Path
    robot_urdf: Path
    rack_urdf: Path
    arm_reference: Path | None = None


def world_files(world_dir: str | Path = '') -> WorldFiles:
    """The world of a run: the files in ``world_dir`` (``run.world_dir``, written by the launcher from the
    scenario's ``description_file``: docs/SYSTEM.md), or with ``''`` the package's config/robot.yaml and
    urdf/ (a node or tool started without a launcher; tests/test_urdf.py keeps those two in agreement)."""
    if not str(world_dir):
        return WorldFiles(config_path(DESCRIPTION_FILE), robot_urdf_path(), rack_urdf_path())
    root = Path(world_dir)
    return WorldFiles(root / DESCRIPTION_FILE, root / ROBOT_URDF_FILE, root / RACK_URDF_FILE,
                      root / ARM_REFERENCE_FILE)
