"""Shared helpers of the analysis layer: result base class, input checks, peak refinement."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

__all__ = ["Result", "as_field", "as_mask", "parabolic_offset", "to_jsonable"]


def to_jsonable(value: Any) -> Any:
    """Convert numpy scalars/arrays, tuples and nested dataclasses to plain JSON types.

    Non-finite floats become ``None`` (JSON has no NaN/inf).
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    return value


class Result:
    """Mixin for the frozen result dataclasses: ``to_dict()`` gives JSON-ready plain types."""

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable(self)


def as_field(a, *, name: str = "field", ndim: int = 2) -> np.ndarray:
    """Return ``a`` as a float64 array of ``ndim`` dimensions, rejecting NaN/inf."""
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-D, got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} is empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def as_mask(mask, shape: tuple[int, ...], *, name: str = "solid") -> np.ndarray:
    """Return a boolean mask of ``shape`` (all False when ``mask`` is None)."""
    if mask is None:
        return np.zeros(shape, dtype=bool)
    m = np.asarray(mask).astype(bool)
    if m.shape != shape:
        raise ValueError(f"{name} has shape {m.shape}, expected {shape}")
    return m


def parabolic_offset(left: float, centre: float, right: float) -> float:
    """Sub-sample offset of the vertex of the parabola through (-1, left), (0, centre), (1, right).

    ``delta = (left - right) / (2 (left - 2 centre + right))``, clipped to [-0.5, 0.5];
    0 when the three points are not a strict maximum (flat or convex).
    """
    denom = left - 2.0 * centre + right
    if not np.isfinite(denom) or denom >= 0.0:
        return 0.0
    return float(np.clip(0.5 * (left - right) / denom, -0.5, 0.5))
