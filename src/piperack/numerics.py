"""The numeric kernels of piperack's processes, pinned so that a lockstep run gives the same numbers on
every x86-64 machine of the x86-64-v3 level (AVX2 and FMA: Intel since Haswell, AMD since Zen).

NumPy and OpenBLAS choose their SIMD kernels by the CPU they load on.  On a machine with AVX-512 NumPy's
reductions and OpenBLAS' SkylakeX kernels add in another order than an AVX2 machine's, so a lockstep
run's summary differs in the last digits (Case 1) or, where the dynamics amplify it, in the third (arm
assist without F_p fell 0.08 s earlier).  Both libraries are told the kernels to use before they load: OpenBLAS
the Haswell ones (``OPENBLAS_CORETYPE``, read by the DYNAMIC_ARCH builds of the NumPy and SciPy wheels),
NumPy none of its AVX-512 ones (``NPY_DISABLE_CPU_FEATURES=X86_V4``).  Neither alone is enough; both
made an AVX-512 Xeon reproduce the summaries committed from a machine without AVX-512 (docs/SYSTEM.md, "The same numbers
on every machine").  A machine below x86-64-v3, or not x86-64 at all, keeps its own kernels: its runs are
deterministic, with numbers of its own; the summary says which kernels a run used.

A value the environment already gives is kept (a deliberate choice of the user's).
"""
from __future__ import annotations

import platform
from pathlib import Path
from typing import Mapping, MutableMapping

# The x86-64-v3 microarchitecture level (the psABI's list, by the flag names of /proc/cpuinfo; lzcnt is 'abm').
X86_64_V3_FLAGS = frozenset({'avx', 'avx2', 'fma', 'f16c', 'bmi1', 'bmi2', 'movbe', 'abm'})
X86_64_V3_KERNELS = {'OPENBLAS_CORETYPE': 'Haswell', 'NPY_DISABLE_CPU_FEATURES': 'X86_V4'}
NATIVE = 'native'


def cpu_flags(cpuinfo: Path = Path('/proc/cpuinfo')) -> frozenset[str]:
    """The feature flags of the first CPU in ``cpuinfo`` (Linux); empty where there is no such file."""
    try:
        text = cpuinfo.read_text()
    except OSError:
        return frozenset()
    for line in text.splitlines():
        key, _, value = line.partition(':')
        if key.strip() == 'flags':
            return frozenset(value.split())
    return frozenset()


def kernel_pins(machine: str, flags: frozenset[str]) -> dict[str, str]:
    """The environment that pins the kernels on a CPU of architecture ``machine`` (``platform.machine()``)
    with ``flags``: the x86-64-v3 kernels where the CPU has them, nothing elsewhere."""
    if machine in ('x86_64', 'AMD64') and X86_64_V3_FLAGS <= flags:
        return dict(X86_64_V3_KERNELS)
    return {}


def pin_numeric_kernels(environ: MutableMapping[str, str]) -> None:
    """Set this machine's pins of :func:`kernel_pins` in ``environ`` where it gives no value of its own.

    Effective in this process only before NumPy is first imported; in every process started with
    ``environ`` afterwards."""
    for key, value in kernel_pins(platform.machine(), cpu_flags()).items():
        environ.setdefault(key, value)


def kernels_in_use(environ: Mapping[str, str]) -> str:
    """The kernel choice ``environ`` makes, as a summary states it: ``'OPENBLAS_CORETYPE=Haswell
    NPY_DISABLE_CPU_FEATURES=X86_V4'``, or ``'native'`` (the libraries' own choice by the CPU)."""
    chosen = [f'{key}={environ[key]}' for key in X86_64_V3_KERNELS if environ.get(key)]
    return ' '.join(chosen) or NATIVE
