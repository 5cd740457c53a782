"""The `piperack` command line.  Every command runs with the numeric kernels pinned (piperack.numerics),
set here, before any command's module imports NumPy."""
import os

from piperack.numerics import pin_numeric_kernels

pin_numeric_kernels(os.environ)
