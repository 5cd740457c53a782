"""The repository is one ament_python package: colcon builds it and the installed executables start."""
import configparser
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent


def console_scripts() -> list[str]:
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / 'setup.cfg')
    lines = cfg['options.entry_points']['console_scripts'].strip().splitlines()
    return [line.split('=')[0].strip() for line in lines if line.strip()]


def test_package_xml_declares_ament_python():
    text = (ROOT / 'package.xml').read_text()
    assert '<package format="3">' in text and '<build_type>ament_python</build_type>' in text
    assert '<exec_depend>rclpy</exec_depend>' in text
    assert (ROOT / 'resource' / 'piperack').is_file()


def test_console_scripts_are_on_path_after_pip_install():
    for name in console_scripts():
        assert (VENV_BIN / name).exists(), f'{name} is not installed: run scripts/setup_env.sh'


@pytest.mark.slow
def test_colcon_build_installs_share_and_lib_executables(tmp_path):
    colcon = VENV_BIN / 'colcon'
    src = tmp_path / 'ws' / 'src' / 'piperack'
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns('.venv', '.git', 'build', 'install', 'log',
                                                              '__pycache__', 'bags', 'runs', '*.egg-info'))
    env = dict(os.environ, PATH=f'{VENV_BIN}{os.pathsep}{os.environ["PATH"]}')
    ws = tmp_path / 'ws'
    subprocess.run([str(colcon), 'build', '--base-paths', 'src'], cwd=ws, env=env, check=True,
                   capture_output=True, timeout=300)
    prefix = ws / 'install' / 'piperack'
    share = prefix / 'share' / 'piperack'
    assert (share / 'package.xml').is_file() and (share / 'urdf' / 'piperack.urdf').is_file()
    assert (share / 'config' / 'robot.yaml').is_file()
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'piperack').is_file()
    lib = prefix / 'lib' / 'piperack'
    for name in console_scripts():
        assert (lib / name).is_file(), f'lib/piperack/{name} missing (ros2 run would not find it)'
    site = next((prefix / 'lib').glob('python3.*/site-packages'))
    # Run the installed copy, not the source tree: PYTHONPATH first, and ament's prefix for the data.
    run_env = dict(env, PYTHONPATH=str(site), AMENT_PREFIX_PATH=str(prefix))
    out = subprocess.run([sys.executable, str(lib / 'piperack'), 'model', '--json'], env=run_env,
                         capture_output=True, text=True, check=True, timeout=120, cwd=tmp_path)
    assert '"arm_joints": 21' in out.stdout
    probe = subprocess.run([sys.executable, '-c', 'import piperack, piperack.resources as r; '
                            'print(piperack.__file__); print(r.share_dir())'], env=run_env,
                           capture_output=True, text=True, check=True, timeout=60, cwd=tmp_path).stdout
    assert str(site) in probe and str(share) in probe
