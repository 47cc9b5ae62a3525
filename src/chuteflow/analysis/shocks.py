"""Bow shock upstream of an obstacle: position, standoff and flow regime (paper Fig. 4).

One measure, :func:`shock_position`, used by ``chuteflow analyze --what shock``, by the sweep
measures ``regime``/``standoff``/``shock_y`` and by the Fig. 4 reproduction: the same call on
the same run gives the same number in all three.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._common import Result, as_field, as_mask

__all__ = ["CentrelineProfile", "FLOW_THRESHOLD", "MOVING_WINDOW", "REGIMES", "ShockMeasurement",
           "centreline_profile", "flow_regime", "incoming_flux", "shock_of_run", "shock_position", "standoff"]

#: the regimes of :func:`shock_position`, in the order of the regime diagram
REGIMES = ("stalled", "subsonic", "detached", "attached", "no_shock")
#: steps over which the incoming flow's flux is averaged to judge whether it moves: a flow of thin
#: travelling waves moves only a fraction of the cells at any one step (issue 11: a one-step
#: judgement called such flows "stalled")
MOVING_WINDOW = 100
#: the incoming flow "moves" when its mean streamwise flux exceeds this fraction of alpha/beta
#: (the stall protocol's threshold, chuteflow.inclination)
FLOW_THRESHOLD = 0.05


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
    """The disturbed zone upstream of an obstacle on its centreline, and the flow regime.

    Attributes
    ----------
    x, tip_y : centreline column and first solid row on it.
    front_y : upstream edge of the disturbed zone (``tip_y`` when there is none).
    shock_y : ``front_y`` as a float, None when no disturbed zone touches the tip.
    standoff : ``tip_y - front_y`` in cells (0 without a disturbed zone).
    upstream_depth : the inflow depth ``h0`` the zone is judged against.
    upstream_flux : mean streamwise flux of the incoming flow in units of alpha/beta
        (:func:`incoming_flux`), None when not given (the ``stalled`` test is then skipped).
    jump3 : depth gained from h0 within 3 rows downstream of the front (0 without a zone).
    deposit_gradient : mean rise of the depth per row from the front to the last row before the tip.
    apex_depth : depth of the last open row before the tip.
    waves : local maxima of the zone's profile followed by a drop of >= 0.05 h0.
    regime : one of :data:`REGIMES` (see :func:`shock_position`).
    """

    x: int
    tip_y: int
    front_y: int
    shock_y: float | None
    standoff: float
    upstream_depth: float
    upstream_flux: float | None
    jump3: float
    deposit_gradient: float
    apex_depth: float
    waves: int
    regime: str


def incoming_flux(flux, depth, solid, *, upstream_depth, flow_scale, tip_y=None, rise=0.05) -> float | None:
    """Mean streamwise mass flux of the incoming flow, in units of ``flow_scale`` (alpha/beta).

    ``flux[y, x]`` is the streamwise flux ``moved * hop_y`` per cell and step averaged over the
    last :data:`MOVING_WINDOW` steps. The mean is taken over the undisturbed open cells
    (``depth <= (1 + rise) h0``) of the upstream half (rows ``0 .. tip_y/2``), or all its open
    cells when fewer than 10 are undisturbed. ``alpha/beta`` is the flux of a layer at the angle
    of repose moving one cell per step; the stall protocol calls a layer flowing above 0.05 of
    it. A flux, not a count of moving cells: intermittent waves and a fast flow that hops over dry
    rows both carry material though few cells move at one step. None when ``flux`` is None.
    """
    if flux is None:
        return None
    d = as_field(depth, name="depth")
    sol = as_mask(solid, d.shape)
    if tip_y is None:
        tip_y = centreline_profile(d, sol).tip_y or d.shape[0]
    rows = slice(0, max(int(tip_y) // 2, 1))
    open_ = ~sol[rows]
    und = open_ & (d[rows] <= (1.0 + rise) * float(upstream_depth))
    sel = und if und.sum() >= 10 else open_
    if not sel.any():
        return None
    return float(np.asarray(flux, dtype=float)[rows][sel].mean() / float(flow_scale))


def _waves(d: np.ndarray, hyst: float) -> int:
    """Local maxima of ``d`` (upstream -> downstream) followed by a drop of at least ``hyst``: the
    waves between the shock and the obstacle (the final rise to the apex is not a wave)."""
    n, rising, top, low = 0, True, -np.inf, np.inf
    for v in d:
        if rising:
            top = max(top, v)
            if v <= top - hyst:
                n, rising, low = n + 1, False, v
        else:
            low = min(low, v)
            if v >= low + hyst:
                rising, top = True, v
    return n


def shock_position(depth, solid, *, upstream_depth=None, upstream_flux=None, x=None, halfwidth=0,
                   inflow_rows=5, rise=0.05, inlet_margin=2, attached_max=2.0,
                   min_flux=FLOW_THRESHOLD) -> ShockMeasurement:
    """The bow shock on the centreline upstream of the obstacle tip, and the flow regime.

    Preconditions (a ValueError otherwise): an obstacle whose tip column (:func:`centreline_profile`)
    holds a solid cell at least 3 rows from the inlet. ``upstream_depth`` is the inflow depth
    ``h0`` (default: the median of the centreline depth over the first ``inflow_rows`` rows,
    an estimate that is wrong when the disturbance reaches the inlet: pass the run's inflow depth).

    On the centreline profile ``d(y)`` the *disturbed zone* is the contiguous run of rows, ending
    at the tip, deeper than ``(1 + rise) h0``; its upstream edge ``front_y`` is the shock (the
    paper: "the location where the bed depth increases abruptly"), ``standoff = tip_y - front_y``.
    Regimes, in this order:

    * ``stalled``: the incoming flow does not move: ``upstream_flux`` (:func:`incoming_flux`) is
      below ``min_flux`` (tested only when ``upstream_flux`` is given);
    * ``no_shock``: flowing, and no zone deeper than ``(1 + rise) h0`` touches the tip: the flow
      reaches the tip undisturbed, or drawn down (shallower than h0; ``apex_depth`` tells which);
    * ``subsonic``: the disturbed zone reaches within ``inlet_margin`` rows of the inlet: the
      obstacle's influence reaches the inflow, no shock stands between;
    * ``attached``: a disturbed zone of at most ``attached_max`` rows at the tip;
    * ``detached``: a standing front further upstream.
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
    dist = d > (1.0 + rise) * h0
    k = tip
    while k > 0 and dist[k - 1]:
        k -= 1
    so = float(tip - k)
    if upstream_flux is not None and upstream_flux < min_flux:
        regime = "stalled"
    elif k >= tip:
        regime = "no_shock"
    elif k < inlet_margin:
        regime = "subsonic"
    elif so <= attached_max:
        regime = "attached"
    else:
        regime = "detached"
    zone = k < tip
    return ShockMeasurement(
        x=prof.x, tip_y=tip, front_y=k, shock_y=float(k) if zone else None, standoff=so, upstream_depth=h0,
        upstream_flux=None if upstream_flux is None else float(upstream_flux),
        jump3=float(d[min(k + 3, tip - 1)] - h0) if zone else 0.0,
        deposit_gradient=float((d[tip - 1] - d[k]) / max(tip - 1 - k, 1)) if zone else 0.0,
        apex_depth=float(d[tip - 1]), waves=_waves(d[k:], 0.05 * h0) if zone else 0, regime=regime)


def shock_of_run(depth, solid, *, upstream_depth, flow_scale, flux=None, **options) -> ShockMeasurement:
    """:func:`shock_position` of a run: its inflow depth ``upstream_depth``, and, when ``flux`` (the
    streamwise flux per cell averaged over the last :data:`MOVING_WINDOW` steps) is given, the
    incoming flow's flux in units of ``flow_scale = alpha / beta`` (:func:`incoming_flux`). The one
    call behind ``chuteflow analyze --what shock``, the sweep measures and the Fig. 4 reproduction."""
    moving = incoming_flux(flux, depth, solid, upstream_depth=upstream_depth, flow_scale=flow_scale)
    return shock_position(depth, solid, upstream_depth=upstream_depth, upstream_flux=moving, **options)


def standoff(depth, solid, **options) -> float:
    """``tip_y - front_y`` in cells (0 without a disturbed zone); options as :func:`shock_position`."""
    return shock_position(depth, solid, **options).standoff


def flow_regime(depth, solid, **options) -> str:
    """One of :data:`REGIMES`; rules and options as in :func:`shock_position`."""
    return shock_position(depth, solid, **options).regime
