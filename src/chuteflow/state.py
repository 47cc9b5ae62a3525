"""The state of the automaton: named fields on the grid, and the volume budget.

Fields (arrays indexed ``[y, x]``):

``height``   free-surface height Z, fixed-point int64 (see :mod:`chuteflow.kernels.fixedpoint`)
``base``     fixed, non-erodible base B, fixed-point int64; material is ``height - base >= 0``
``solid``    bool; solid cells hold no material and receive none
``vx, vy``   velocity memory of the viscosity rule (Eq. 4), float64, h.u./cell
``inflow_memory``  velocity memory of the inlet ghost row, float64, shape (nx,)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from chuteflow.errors import StateError
from chuteflow.kernels.fixedpoint import INV_SCALE, MAX_ABS_HEIGHT, exact_sum, to_fixed, to_float


@dataclass(frozen=True)
class Budget:
    """Exact volume accounting in fixed-point units (Python integers: no overflow, no rounding).

    ``error = volume + outflow - inflow - initial`` is zero at every step of every run.
    """

    step: int
    volume: int
    inflow: int
    outflow: int
    initial: int

    @property
    def error(self) -> int:
        return self.volume + self.outflow - self.inflow - self.initial

    def as_floats(self) -> dict:
        return {k: getattr(self, k) * INV_SCALE for k in ("volume", "inflow", "outflow", "initial")} | {
            "error_units": self.error}


@dataclass
class State:
    height: np.ndarray
    base: np.ndarray
    solid: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    inflow_memory: np.ndarray
    step: int = 0
    inflow: int = 0
    outflow: int = 0
    initial_volume: int = field(default=-1)

    def __post_init__(self):
        if self.initial_volume < 0:
            self.initial_volume = self.volume()

    @property
    def shape(self) -> tuple[int, int]:
        return self.height.shape

    @classmethod
    def from_depth(cls, depth: ArrayLike, base: ArrayLike, solid: ArrayLike) -> "State":
        """A state at rest from float fields of depth and base (h.u.)."""
        depth = np.asarray(depth, dtype=np.float64)
        base = np.asarray(base, dtype=np.float64)
        solid = np.asarray(solid, dtype=bool)
        check_fields(depth, base, solid)
        b = to_fixed(base)
        h = b + to_fixed(np.where(solid, 0.0, depth))
        ny, nx = depth.shape
        return cls(height=h, base=b, solid=solid.copy(), vx=np.zeros((ny, nx)), vy=np.zeros((ny, nx)),
                   inflow_memory=np.zeros(nx))

    def volume(self) -> int:
        """Material in the domain, fixed-point units (exact)."""
        return exact_sum((self.height - self.base)[~self.solid])

    def budget(self) -> Budget:
        return Budget(self.step, self.volume(), self.inflow, self.outflow, self.initial_volume)

    def depth(self) -> np.ndarray:
        return to_float(self.height - self.base)

    def surface(self) -> np.ndarray:
        return to_float(self.height)

    def copy(self) -> "State":
        return State(self.height.copy(), self.base.copy(), self.solid.copy(), self.vx.copy(), self.vy.copy(),
                     self.inflow_memory.copy(), self.step, self.inflow, self.outflow, self.initial_volume)

    def equals(self, other: "State") -> bool:
        """Bit-for-bit equality of every field and counter."""
        return (self.step == other.step and self.inflow == other.inflow and self.outflow == other.outflow
                and np.array_equal(self.height, other.height) and np.array_equal(self.base, other.base)
                and np.array_equal(self.solid, other.solid)
                and np.array_equal(self.vx.view(np.int64), other.vx.view(np.int64))
                and np.array_equal(self.vy.view(np.int64), other.vy.view(np.int64))
                and np.array_equal(self.inflow_memory.view(np.int64), other.inflow_memory.view(np.int64)))


def check_fields(depth: np.ndarray, base: np.ndarray, solid: np.ndarray) -> None:
    """Reject fields that are not a valid state, with a one-line reason."""
    if depth.ndim != 2 or depth.shape != base.shape or depth.shape != solid.shape:
        raise StateError(f"initial fields must be 2-D arrays of one shape; got depth {depth.shape}, base {base.shape}, solid {solid.shape}")
    for name, a in (("depth", depth), ("base", base)):
        bad = ~np.isfinite(a)
        if bad.any():
            j, i = np.argwhere(bad)[0]
            raise StateError(f"initial {name} is not finite at (y={j}, x={i}): {a[j, i]}")
    neg = (depth < 0) & ~solid
    if neg.any():
        j, i = np.argwhere(neg)[0]
        raise StateError(f"initial depth is negative at (y={j}, x={i}): {depth[j, i]} (material must be >= 0)")
    if solid.all():
        raise StateError("obstacles cover the whole domain: at least one cell must be open")
    if np.abs(base).max(initial=0) + np.abs(depth).max(initial=0) >= MAX_ABS_HEIGHT:
        raise StateError(f"heights must stay below {MAX_ABS_HEIGHT:.3g} h.u. in magnitude")


#: dtype and shape (in terms of ny, nx) of every array of a state
STATE_ARRAYS = {"height": (np.int64, 2), "base": (np.int64, 2), "solid": (np.bool_, 2),
                "vx": (np.float64, 2), "vy": (np.float64, 2), "inflow_memory": (np.float64, 1)}


def check_state(arrays, counters, shape: tuple[int, int], *, where: str = "state") -> None:
    """Reject a state (a mapping or a :class:`State`) that the kernel must never see, with a
    one-line reason: a wrong dtype or shape, a non-finite velocity memory, a height out of the
    fixed-point range, material below the base or in a solid cell, negative counters, or a
    volume budget that does not add up. ``counters`` holds step, inflow, outflow and
    initial_volume (or is None to take them from a State)."""
    get = (lambda k: getattr(arrays, k)) if isinstance(arrays, State) else arrays.__getitem__
    if counters is None:
        counters = {k: getattr(arrays, k) for k in ("step", "inflow", "outflow", "initial_volume")}
    ny, nx = shape
    a = {}
    for name, (dtype, ndim) in STATE_ARRAYS.items():
        x = get(name)
        want = (ny, nx) if ndim == 2 else (nx,)
        if not isinstance(x, np.ndarray) or x.dtype != dtype or x.shape != want:
            got = f"{x.dtype} {x.shape}" if isinstance(x, np.ndarray) else type(x).__name__
            raise StateError(f"{where}: '{name}' must be a {np.dtype(dtype)} array of shape {want}, got {got}")
        a[name] = x
    for name in ("vx", "vy", "inflow_memory"):
        bad = ~np.isfinite(a[name])
        if bad.any():
            at = tuple(int(i) for i in np.argwhere(bad)[0])
            raise StateError(f"{where}: '{name}' is not finite at {at}")
    limit = int(MAX_ABS_HEIGHT) << 24
    for name in ("height", "base"):
        if a[name].size and int(np.abs(a[name]).max()) >= limit:
            raise StateError(f"{where}: '{name}' is out of range (heights must stay below {MAX_ABS_HEIGHT:.3g} h.u.)")
    depth = a["height"] - a["base"]
    below = (depth < 0) & ~a["solid"]
    if below.any():
        j, i = np.argwhere(below)[0]
        raise StateError(f"{where}: height is below the base at (y={j}, x={i}) (depth must be >= 0)")
    inside = (depth != 0) & a["solid"]
    if inside.any():
        j, i = np.argwhere(inside)[0]
        raise StateError(f"{where}: the solid cell (y={j}, x={i}) holds material")
    if a["solid"].all():
        raise StateError(f"{where}: every cell is solid: at least one cell must be open")
    for k in ("step", "inflow", "outflow", "initial_volume"):
        v = counters[k]
        # inflow is net: a held inlet (boundary.inflow_rule = held) takes back what piles above it
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or (v < 0 and k != "inflow"):
            raise StateError(f"{where}: {k} = {v!r} must be an integer" + ("" if k == "inflow" else " >= 0"))
    volume = exact_sum(depth[~a["solid"]])  # an int64 sum can wrap (docs/model.md, the bound)
    error = volume + int(counters["outflow"]) - int(counters["inflow"]) - int(counters["initial_volume"])
    if error != 0:
        raise StateError(f"{where}: the volume budget does not add up (volume + outflow - inflow - initial "
                         f"= {error} units, not 0)")
