"""Bow shock upstream of an obstacle: position, standoff and flow regime (paper Fig. 4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._common import Result, as_field, as_mask, parabolic_offset

__all__ = ["CentrelineProfile", "ShockMeasurement", "centreline_profile", "shock_position",
           "standoff", "flow_regime"]

REGIMES = ("subsonic", "detached", "attached")


@dataclass(frozen=True, eq=False)
class CentrelineProfile(Result):
    """Depth along y on the column ``x`` through the obstacle tip.

    ``depth[y]`` (mean over columns ``x - halfwidth .. x + halfwidth``), ``tip_y`` the most
    upstream solid row on column ``x`` (None if the column has no solid cell).
    """

    x: int
    tip_y: int | None
    depth: np.ndarray


def _tip(solid: np.ndarray):
    rows = np.nonzero(solid.any(axis=1))[0]
    if rows.size == 0:
        return None, None
    y0 = int(rows[0])
    xs = np.nonzero(solid[y0])[0]
    return y0, int(round(float(xs.mean())))


def centreline_profile(depth, solid, *, x=None, halfwidth=0) -> CentrelineProfile:
    """Streamwise depth profile on the obstacle's centreline.

    ``x`` defaults to the column of the obstacle tip: the mean x of the solid cells of the most
    upstream row that holds any solid cell (for a wedge pointing upstream, its apex). Without any
    solid cell it defaults to the middle column ``nx // 2``. ``halfwidth > 0`` averages the
    profile over ``2 halfwidth + 1`` columns (periodic in x) to reduce noise.
    ``tip_y`` is the first solid row on column ``x``.
    """
    d = as_field(depth, name="depth")
    sol = as_mask(solid, d.shape)
    ny, nx = d.shape
    if x is None:
        _, xt = _tip(sol)
        x = nx // 2 if xt is None else xt
    x = int(x)
    if not 0 <= x < nx:
        raise ValueError(f"x={x} outside 0..{nx - 1}")
    cols = [(x + k) % nx for k in range(-int(halfwidth), int(halfwidth) + 1)]
    prof = d[:, cols].mean(axis=1)
    rows = np.nonzero(sol[:, x])[0]
    tip_y = int(rows[0]) if rows.size else None
    return CentrelineProfile(x=x, tip_y=tip_y, depth=prof)


@dataclass(frozen=True, eq=False)
class ShockMeasurement(Result):
    """Shock on the centreline upstream of an obstacle.

    Attributes
    ----------
    x, tip_y : centreline column and first solid row on it.
    shock_y : y of the abrupt rise (a half-integer for a one-cell step: the jump lies between
        rows ``floor`` and ``ceil`` of it), refined below a cell; None if no rise exceeds
        the threshold.
    standoff : ``tip_y - shock_y`` in cells (None without shock).
    upstream_depth : inflow depth ``h0`` used for the threshold.
    max_rise : the largest one-cell rise ``d[y+1] - d[y]`` upstream of the tip.
    jump : the depth gained across the shock (over the contiguous run of steep rises).
    threshold : the rise a cell pair must reach to count as a shock (``jump_threshold * h0``).
    regime : "subsonic", "detached" or "attached" (see :func:`flow_regime`).
    """

    x: int
    tip_y: int
    shock_y: float | None
    standoff: float | None
    upstream_depth: float
    max_rise: float
    jump: float
    threshold: float
    regime: str


def shock_position(depth, solid, *, x=None, halfwidth=0, upstream_depth=None, inflow_rows=5,
                   jump_threshold=0.1, inlet_margin=2, detached_min=2.0) -> ShockMeasurement:
    """Locate the bow shock on the centreline upstream of the obstacle tip.

    On the centreline profile ``d(y)`` (:func:`centreline_profile`), for rows upstream of the
    tip, the one-cell rise is ``g(y) = d(y+1) - d(y)``, ``0 <= y < tip_y - 1``. With the inflow
    depth ``h0`` (``upstream_depth``; default the median of ``d`` over the first ``inflow_rows``
    rows) a rise counts as abrupt when ``g >= jump_threshold * h0``. The shock is the most
    upstream contiguous run of abrupt rises; its position is the location of the largest ``g``
    in that run, ``y + 1/2``, refined with a parabola through the neighbouring rises.
    ``standoff = tip_y - shock_y``.

    Regime (defaults: ``jump_threshold = 0.1``, ``inlet_margin = 2``, ``detached_min = 2``):
      * ``"subsonic"``: no abrupt rise (the depth rises smoothly toward the obstacle), or the
        first abrupt rise lies within ``inlet_margin`` rows of the inlet (the disturbance
        reaches the inlet: no standing shock);
      * ``"detached"``: a shock with ``standoff >= detached_min`` cells;
      * ``"attached"``: a shock closer than ``detached_min`` to the tip (a jump onto the last
        one or two fluid cells gives standoff 1.5).
    """
    prof = centreline_profile(depth, solid, x=x, halfwidth=halfwidth)
    if prof.tip_y is None:
        raise ValueError(f"column x={prof.x} holds no solid cell: no obstacle tip")
    tip = prof.tip_y
    if tip < 3:
        raise ValueError("the obstacle tip is too close to the inlet to measure a shock")
    d = prof.depth[:tip]
    if upstream_depth is None:
        h0 = float(np.median(d[: max(1, min(int(inflow_rows), tip - 1))]))
    else:
        h0 = float(upstream_depth)
    g = np.diff(d)  # g[y] = d[y+1] - d[y], y = 0 .. tip-2
    thr = float(jump_threshold) * abs(h0)
    max_rise = float(g.max()) if g.size else 0.0
    steep = np.nonzero(g >= thr)[0] if thr > 0 else np.nonzero(g > 0)[0]
    if steep.size == 0:
        return ShockMeasurement(x=prof.x, tip_y=tip, shock_y=None, standoff=None,
                                upstream_depth=h0, max_rise=max_rise, jump=0.0, threshold=thr,
                                regime="subsonic")
    start = int(steep[0])
    end = start
    while end + 1 < g.size and g[end + 1] >= thr:
        end += 1
    k = start + int(np.argmax(g[start:end + 1]))
    left = g[k - 1] if k >= 1 else 0.0
    right = g[k + 1] if k + 1 < g.size else 0.0
    shock_y = k + 0.5 + parabolic_offset(left, g[k], right)
    jump = float(d[end + 1] - d[start])
    so = float(tip - shock_y)
    if start < inlet_margin:
        regime = "subsonic"
    elif so >= detached_min:
        regime = "detached"
    else:
        regime = "attached"
    return ShockMeasurement(x=prof.x, tip_y=tip, shock_y=float(shock_y), standoff=so,
                            upstream_depth=h0, max_rise=max_rise, jump=jump, threshold=thr,
                            regime=regime)


def standoff(depth, solid, **options) -> float | None:
    """``tip_y - shock_y`` in cells (None when there is no shock); options as :func:`shock_position`."""
    return shock_position(depth, solid, **options).standoff


def flow_regime(depth, solid, **options) -> str:
    """"subsonic", "detached" or "attached"; rules and options as in :func:`shock_position`."""
    return shock_position(depth, solid, **options).regime
