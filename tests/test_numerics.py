"""piperack.numerics: which kernels a machine is pinned to, and that a run's processes use them."""
from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from piperack.launch.supervisor import isolated_env
from piperack.numerics import (
    NATIVE,
    X86_64_V3_FLAGS,
    X86_64_V3_KERNELS,
    cpu_flags,
    kernel_pins,
    kernels_in_use,
    pin_numeric_kernels,
)

V3_MACHINE = platform.machine() == 'x86_64' and X86_64_V3_FLAGS <= cpu_flags()

# What NumPy and its OpenBLAS chose, from inside a process (OpenBLAS' own name of its kernels).
PROBE = """
import ctypes, glob, json, numpy
from numpy._core._multiarray_umath import __cpu_features__
blas = ctypes.CDLL(glob.glob(numpy.__path__[0] + '.libs/libscipy_openblas64_*.so')[0])
blas.scipy_openblas_get_corename64_.restype = ctypes.c_char_p
print(json.dumps({'numpy_avx512': __cpu_features__['X86_V4'],
                  'openblas': blas.scipy_openblas_get_corename64_().decode()}))
"""


def test_cpu_flags_are_read_from_the_first_cpu(tmp_path: Path) -> None:
    cpuinfo = tmp_path / 'cpuinfo'
    cpuinfo.write_text('processor\t: 0\nflags\t\t: fpu sse2 avx2 fma\n\nprocessor\t: 1\nflags\t\t: fpu\n')
    assert cpu_flags(cpuinfo) == {'fpu', 'sse2', 'avx2', 'fma'}
    assert cpu_flags(tmp_path / 'missing') == frozenset()


def test_only_an_x86_64_v3_cpu_is_pinned() -> None:
    assert kernel_pins('x86_64', X86_64_V3_FLAGS | {'avx512f'}) == X86_64_V3_KERNELS
    assert kernel_pins('x86_64', X86_64_V3_FLAGS - {'fma'}) == {}   # Haswell's kernels would not run there
    assert kernel_pins('aarch64', X86_64_V3_FLAGS) == {}


def test_a_value_of_the_environment_is_kept() -> None:
    environ = {'OPENBLAS_CORETYPE': 'Zen'}
    pin_numeric_kernels(environ)
    assert environ['OPENBLAS_CORETYPE'] == 'Zen'
    assert kernels_in_use(environ).startswith('OPENBLAS_CORETYPE=Zen')
    assert kernels_in_use({}) == NATIVE


@pytest.mark.skipif(not V3_MACHINE, reason='the pins apply to x86-64-v3 machines only; this CPU keeps its own')
def test_a_node_of_a_run_uses_the_pinned_kernels(tmp_path: Path) -> None:
    """Started with a run's environment, NumPy dispatches no AVX-512 loop and OpenBLAS runs its Haswell
    kernels, whatever this CPU offers beyond x86-64-v3."""
    base = {k: v for k, v in os.environ.items() if k not in X86_64_V3_KERNELS}
    env = isolated_env(97, tmp_path, base=base)
    chosen = json.loads(subprocess.run([sys.executable, '-c', PROBE], env=env, capture_output=True, text=True,
                                       check=True).stdout)
    assert chosen == {'numpy_avx512': False, 'openblas': 'Haswell'}


@pytest.mark.skipif(not V3_MACHINE, reason='the pins apply to x86-64-v3 machines only; this CPU keeps its own')
def test_the_test_process_computes_with_the_kernels_of_the_runs() -> None:
    """tests/conftest.py pins the kernels before NumPy loads: the in-process chains of the tests compare
    bit for bit with the runs."""
    from numpy._core._multiarray_umath import __cpu_features__
    assert __cpu_features__['X86_V4'] is False
