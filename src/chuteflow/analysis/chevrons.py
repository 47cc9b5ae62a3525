"""Chevrons near a side wall (paper Figs. 6, 7): crest-line angle, orientation, wall distance.

Geometry and conventions
------------------------
The wall runs along y (streamwise, downhill +y). ``s`` is the distance from the wall in cells:
``s = x - x_wall`` for the left wall, ``s = x_wall - x`` for the right wall, where ``x_wall``
is the outermost column holding any fluid cell on that side (column 0 / nx-1 without solid
sidewalls). A crest line ``y = a + c s`` makes the angle ``theta`` with the wall,
``tan(theta) = |ds/dy| = 1/|c|`` (0 deg: parallel to the wall, 90 deg: across the chute).

Orientation: a Lambda-shaped chevron points upstream: its apex, toward the chute centre, lies
upstream of the arms, which trail downstream toward the walls. Along an arm, going away from
the wall, the crest therefore moves upstream: ``c = dy/ds < 0`` is ``"upstream"`` (Lambda);
``c > 0`` is ``"downstream"`` (V-shaped, the naive expectation of the paper, where the faster
centre drags the crest downhill); ``c = 0`` (an arm straight across) is ``"none"``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter, gaussian_filter1d, uniform_filter1d
from scipy.stats import siegelslopes

from ._common import Result, as_field, as_mask, parabolic_offset

__all__ = ["Chevron", "ChevronTrack", "chevron_near_wall", "chevron_track", "dominant_ridge_line",
           "ridge_field", "ridge_tracks", "wall_ridge_lines"]


@dataclass(frozen=True, eq=False)
class Chevron(Result):
    """A crest line next to a wall.

    Attributes
    ----------
    wall : "left" or "right"; ``wall_x`` its column.
    angle_deg : angle between crest line and wall, ``atan(1 / |dy/ds|)`` in degrees.
    slope : ``c = dy/ds`` of the fitted line (rows per column away from the wall).
    intercept : ``a``, the y where the fitted line meets the wall (s = 0).
    orientation : "upstream" (Lambda), "downstream" (V) or "none".
    distance_from_wall : amplitude-weighted mean distance ``sum s A(s) / sum A(s)`` of the
        crest points kept; ``extent``: (min, max) distance of those points.
    s, y, amplitude : the tracked crest points (distance, sub-cell row, detrended crest height);
        ``kept`` marks those used for the fit (``amplitude >= min_amplitude * max``).
    """

    wall: str
    wall_x: int
    angle_deg: float
    slope: float
    intercept: float
    orientation: str
    distance_from_wall: float
    extent: tuple[float, float]
    s: np.ndarray
    y: np.ndarray
    amplitude: np.ndarray
    kept: np.ndarray


def _wall_x(sol: np.ndarray, wall: str) -> int:
    open_cols = np.nonzero((~sol).any(axis=0))[0]
    if open_cols.size == 0:
        raise ValueError("no fluid column")
    return int(open_cols[0] if wall == "left" else open_cols[-1])


def _detrend_column(p: np.ndarray, detrend) -> np.ndarray:
    if detrend == "mean":
        return p - p.mean()
    t = np.arange(p.size, dtype=float)
    if detrend == "linear":
        c = np.polyfit(t, p, 1)
        return p - np.polyval(c, t)
    if detrend == "robust":
        r = siegelslopes(p, t)
        return p - (r.intercept + r.slope * t)
    if isinstance(detrend, (int, np.integer)) and detrend >= 3:
        return p - uniform_filter1d(p, size=int(detrend), mode="nearest")
    raise ValueError("detrend must be 'robust', 'linear', 'mean' or a window length >= 3")


def chevron_near_wall(depth, *, wall="left", band=None, solid=None, y_range=None,
                      detrend="robust", smooth=0.0, max_jump=40, min_amplitude=0.2) -> Chevron:
    """Detect the dominant crest line in a band of columns next to a wall and fit ``y = a + c s``.

    Steps: (1) for each column at distance ``s`` in ``band`` (an int width: ``0 <= s < band``,
    default ``max(4, nx // 4)``; or a pair ``(s_min, s_max)``, end excluded), take the streamwise
    profile ``p(y)`` over ``y_range`` (slice, default all rows), remove a trend (``detrend``:
    "robust", default: Siegel's repeated-median line along y, which the crest itself barely
    pulls; "linear": least-squares line (biased toward the crest when it is wide); "mean";
    or an int: a running mean of that many rows), and
    optionally Gaussian-smooth it along y with ``smooth`` (sigma, rows). (2) Seed on the column
    whose profile has the highest maximum; track the crest column by column away from the seed
    in both directions: the new crest is the maximum within ``max_jump`` rows of the position
    predicted from the slope of the crest points so far, refined with a parabola. (3) Keep
    crest points whose detrended height is ``>= min_amplitude`` times the largest, and fit the
    line by least squares weighted by that height. Angle and orientation: see the module
    docstring. Solid cells are treated as the column's mean (no crest there).
    """
    if wall not in ("left", "right"):
        raise ValueError("wall must be 'left' or 'right'")
    d = as_field(depth, name="depth")
    sol = as_mask(solid, d.shape)
    ny, nx = d.shape
    x0 = _wall_x(sol, wall)
    if band is None:
        band = max(4, nx // 4)
    s_lo, s_hi = (0, int(band)) if np.isscalar(band) else (int(band[0]), int(band[1]))
    rows = np.arange(ny) if y_range is None else np.arange(ny)[y_range]
    if rows.size < 5:
        raise ValueError("need at least 5 rows")
    ss, profs = [], []
    for s in range(s_lo, s_hi):
        x = x0 + s if wall == "left" else x0 - s
        if not 0 <= x < nx:
            break
        p = d[rows, x].copy()
        fl = ~sol[rows, x]
        if fl.sum() < 5:
            continue
        p[~fl] = p[fl].mean()
        p = _detrend_column(p, detrend)
        if smooth:
            p = gaussian_filter1d(p, float(smooth), mode="nearest")
        ss.append(s)
        profs.append(p)
    if len(ss) < 2:
        raise ValueError("the band holds fewer than two usable columns")
    ss = np.asarray(ss, float)
    prof = np.asarray(profs)
    n = prof.shape[1]
    yc = np.full(len(ss), np.nan)
    amp = np.full(len(ss), np.nan)

    def crest_at(i, centre):
        lo = max(0, int(np.floor(centre - max_jump)))
        hi = min(n, int(np.ceil(centre + max_jump)) + 1)
        if hi - lo < 1:
            lo, hi = 0, n
        k = lo + int(np.argmax(prof[i, lo:hi]))
        left = prof[i, k - 1] if k > 0 else prof[i, k]
        right = prof[i, k + 1] if k + 1 < n else prof[i, k]
        off = parabolic_offset(left, prof[i, k], right)
        yc[i], amp[i] = k + off, prof[i, k]

    seed = int(np.argmax(prof.max(axis=1)))
    k = int(np.argmax(prof[seed]))
    crest_at(seed, k)
    for direction in (1, -1):
        i = seed + direction
        while 0 <= i < len(ss):
            done = np.nonzero(np.isfinite(yc))[0]
            near = done[np.argsort(np.abs(done - i))][:5]
            if near.size >= 2 and np.ptp(ss[near]) > 0:
                c = np.polyfit(ss[near], yc[near], 1)
                pred = np.polyval(c, ss[i])
            else:
                pred = yc[i - direction]
            crest_at(i, pred)
            i += direction
    kept = amp >= min_amplitude * np.nanmax(amp)
    if kept.sum() < 2:
        raise ValueError("fewer than two crest points above min_amplitude")
    wgt = np.clip(amp[kept], 0, None)
    if wgt.sum() <= 0:
        wgt = np.ones(kept.sum())
    c, a = np.polyfit(ss[kept], yc[kept], 1, w=np.sqrt(wgt))
    angle = float(np.degrees(np.arctan2(1.0, abs(c))))
    orient = "none" if c == 0 else ("upstream" if c < 0 else "downstream")
    dist = float(np.sum(ss[kept] * wgt) / wgt.sum())
    return Chevron(wall=wall, wall_x=x0, angle_deg=angle, slope=float(c),
                   intercept=float(a + (rows[0] if rows.size else 0)), orientation=orient,
                   distance_from_wall=dist, extent=(float(ss[kept].min()), float(ss[kept].max())),
                   s=ss, y=yc + rows[0], amplitude=amp, kept=kept)


@dataclass(frozen=True, eq=False)
class ChevronTrack(Result):
    """:func:`chevron_near_wall` over snapshots.

    ``times``, ``angle_deg``, ``distance_from_wall``, ``orientation`` per snapshot;
    ``angle_rate`` and ``distance_rate`` the least-squares slopes against time (deg/step,
    cells/step); ``angle_decreasing`` / ``distance_increasing``: strictly monotone in time.
    """

    times: np.ndarray
    angle_deg: np.ndarray
    distance_from_wall: np.ndarray
    orientation: tuple[str, ...]
    angle_rate: float
    distance_rate: float
    angle_decreasing: bool
    distance_increasing: bool
    chevrons: tuple[Chevron, ...]


def chevron_track(snapshots, *, times=None, **options) -> ChevronTrack:
    """Run :func:`chevron_near_wall` (``options``) on each (y, x) snapshot of a sequence / stack.

    ``times`` defaults to 0, 1, 2, ... (e.g. pass the step numbers 7500, 12300, 17300).
    """
    chevs = tuple(chevron_near_wall(s, **options) for s in snapshots)
    if not chevs:
        raise ValueError("no snapshots")
    t = np.arange(len(chevs), dtype=float) if times is None else np.asarray(times, float)
    if t.shape != (len(chevs),):
        raise ValueError("times must match the number of snapshots")
    ang = np.array([c.angle_deg for c in chevs])
    dist = np.array([c.distance_from_wall for c in chevs])
    if len(chevs) >= 2 and np.ptp(t) > 0:
        ar, dr = float(np.polyfit(t, ang, 1)[0]), float(np.polyfit(t, dist, 1)[0])
    else:
        ar = dr = 0.0
    order = np.argsort(t)
    return ChevronTrack(times=t, angle_deg=ang, distance_from_wall=dist,
                        orientation=tuple(c.orientation for c in chevs), angle_rate=ar,
                        distance_rate=dr,
                        angle_decreasing=bool(len(t) >= 2 and np.all(np.diff(ang[order]) < 0)),
                        distance_increasing=bool(len(t) >= 2 and np.all(np.diff(dist[order]) > 0)),
                        chevrons=chevs)


def ridge_field(depth: np.ndarray, sigma: float = 1.0) -> np.ndarray:
    """Ridge strength: the positive part of minus the cross-stream second difference of the
    depth smoothed by a Gaussian of ``sigma`` cells (h.u./cell^2)."""
    s = gaussian_filter(np.asarray(depth, float), sigma, mode="nearest")
    lap = np.zeros_like(s)
    lap[:, 1:-1] = s[:, :-2] + s[:, 2:] - 2 * s[:, 1:-1]
    return np.maximum(-lap, 0.0)


def ridge_tracks(band: np.ndarray, x_offset: int, *, threshold: float, min_rows: int, max_jump: int = 2):
    """Ridge lines in a wall band (rows y downstream; column c = distance from the wall -
    ``x_offset``): per-row ridge maxima above ``threshold`` linked row to row (nearest within
    ``max_jump`` cells), each track of >= ``min_rows`` rows fitted by ``x = a + b y``.

    ``b < 0``: the line comes closer to the wall downstream, i.e. it leans upstream away from the
    wall (a Lambda, upstream-pointing chevron arm); ``b > 0``: a V (downstream-pointing) arm.
    """
    ny, nb = band.shape
    open_tracks: list[list[tuple[int, int]]] = []
    done: list[list[tuple[int, int]]] = []
    for y in range(ny):
        r = band[y]
        peaks = [i for i in range(1, nb - 1) if r[i] > threshold and r[i] >= r[i - 1] and r[i] > r[i + 1]]
        used: set[int] = set()
        still = []
        for tr in open_tracks:
            ly, lx = tr[-1]
            cand = [p for p in peaks if abs(p - lx) <= max_jump and p not in used]
            if cand and y - ly == 1:
                p = min(cand, key=lambda q: abs(q - lx))
                used.add(p)
                tr.append((y, p))
                still.append(tr)
            else:
                done.append(tr)
        for p in peaks:
            if p not in used:
                still.append([(y, p)])
        open_tracks = still
    done.extend(open_tracks)
    out = []
    for tr in done:
        if len(tr) < min_rows:
            continue
        ys = np.array([t[0] for t in tr], float)
        xs = np.array([t[1] for t in tr], float) + x_offset
        b, a = np.polyfit(ys, xs, 1)
        strength = float(np.mean([band[t[0], t[1]] for t in tr]))
        out.append(dict(y0=int(ys[0]), y1=int(ys[-1]), rows=len(tr), slope=float(b),
                        angle=float(np.degrees(np.arctan(abs(b)))), lam=bool(b < 0),
                        distance=float(xs.mean()), strength=strength, weight=strength * len(tr)))
    return out


def wall_ridge_lines(depth, *, notch_width: int = 0, threshold: float = 0.1, min_rows: int = 12,
                     edge_rows: int = 5, walls=("left", "right")) -> dict:
    """Chevron arms near the side walls: the ridge lines of :func:`ridge_field` in the band from
    just outside the notches' imprint (``notch_width + 3`` cells from the wall) to a quarter of
    the width, per wall (the right wall mirrored), as :func:`ridge_tracks` finds them. Each line
    is a dict: rows ``y0 .. y1``, ``slope`` dx/dy, ``angle`` to the wall (degrees), ``lam``
    (leans upstream away from the wall: an upstream-pointing Lambda arm), ``distance`` (mean
    cells from the wall), ``strength`` and ``weight`` (strength x rows).

    The reproduction of Figs. 6 and 7 and ``chuteflow analyze --what chevrons`` call this."""
    d = as_field(depth, name="depth")
    nx = d.shape[1]
    x0 = int(notch_width) + 3
    x1 = max(x0 + 4, nx // 4)
    r = ridge_field(d)[edge_rows:-edge_rows]
    sides = {"left": r, "right": r[:, ::-1]}
    return {side: ridge_tracks(sides[side][:, x0:x1 + 1], x0, threshold=threshold, min_rows=min_rows)
            for side in walls}


def dominant_ridge_line(tracks: dict):
    """The most prominent ridge line (largest strength x rows) over the walls, or None."""
    allt = [dict(t, side=s) for s, ts in tracks.items() for t in ts]
    return max(allt, key=lambda t: t["weight"]) if allt else None
