"""Kernel layer: pure functions on arrays. ``compiled`` is the hot loop, ``reference`` the oracle."""

from chuteflow.kernels.fixedpoint import FRAC_BITS, INV_SCALE, SCALE, to_fixed, to_float
from chuteflow.kernels.params import StepParams

__all__ = ["FRAC_BITS", "SCALE", "INV_SCALE", "to_fixed", "to_float", "StepParams"]
