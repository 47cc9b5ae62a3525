"""Kernel layer: pure functions on arrays. ``compiled`` is the hot loop, ``reference`` the oracle."""

from chuteflow.kernels.fixedpoint import FRAC_BITS, INV_SCALE, SCALE, to_fixed, to_float
from chuteflow.kernels.params import StepParams

#: called as ``hook("start", name)`` before a compiled entry point's first call in this process
#: (when Numba compiles it or loads it from its cache) and ``hook("end", name, seconds,
#: compiled)`` after; :func:`chuteflow.progress.watch_kernel` installs the CLI's notice
first_call_hooks: list = []

__all__ = ["first_call_hooks", "FRAC_BITS", "SCALE", "INV_SCALE", "to_fixed", "to_float", "StepParams"]
