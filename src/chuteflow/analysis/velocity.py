"""Streamwise and spanwise velocity profiles as in the paper's Fig. 5c."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks

from ._common import Result

__all__ = ["ExtremaVelocities", "VelocityProfiles", "gradient_correlation", "interp_periodic", "periodic_extrema",
           "velocity_at_extrema", "velocity_profiles"]


def _stack(a, name):
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3:
        raise ValueError(f"{name} must be (t, y, x) or (y, x), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


@dataclass(frozen=True, eq=False)
class VelocityProfiles(Result):
    """Column-averaged velocities in cells per step.

    ``u[x]`` streamwise (+ = downstream), ``w[x]`` spanwise (+ = toward +x), ``weight[x]`` the
    total weight of the column (volume moved, cells or depth, per ``weighting``), ``n_steps``.
    """

    u: np.ndarray
    w: np.ndarray
    weight: np.ndarray
    weighting: str
    n_steps: int


def velocity_profiles(moved, hop_x, hop_y, *, weighting="moved", depth=None,
                      solid=None) -> VelocityProfiles:
    """Velocity profiles: distance material travels per step, averaged along streamwise columns.

    Inputs are per-cell arrays for ``t`` steps, shaped (t, y, x) (or lists of (y, x)):
    ``moved`` the volume the cell emitted in the step, ``hop_x``, ``hop_y`` its integer hop.

    ``weighting``:
      * ``"moved"`` (default): the volume-weighted mean hop of the material that moved,
        ``u(x) = sum_t sum_y moved hop_y / sum_t sum_y moved`` and ``w(x)`` likewise with
        ``hop_x``;
      * ``"cells"``: the plain mean over cells of the hop actually made,
        ``u(x) = mean_{t,y} [moved > 0] hop_y`` (a cell that emits nothing contributes 0);
      * ``"depth"``: bulk material velocity, flux over resident volume,
        ``u(x) = sum moved hop_y / sum depth`` (needs ``depth`` of the same shape).

    Solid cells (``solid``, (y, x)) are left out. A column with zero total weight has ``u = w = 0``.
    """
    m = _stack(moved, "moved")
    hx = _stack(hop_x, "hop_x")
    hy = _stack(hop_y, "hop_y")
    if not (m.shape == hx.shape == hy.shape):
        raise ValueError("moved, hop_x and hop_y differ in shape")
    fluid = np.ones(m.shape[1:], bool) if solid is None else ~np.asarray(solid, bool)
    if fluid.shape != m.shape[1:]:
        raise ValueError("solid has the wrong shape")
    f = fluid[None].astype(float)
    if weighting == "moved":
        wgt = m * f
        num_u, num_w = (wgt * hy).sum(axis=(0, 1)), (wgt * hx).sum(axis=(0, 1))
    elif weighting == "cells":
        active = (m > 0) * f
        wgt = np.broadcast_to(f, m.shape)
        num_u, num_w = (active * hy).sum(axis=(0, 1)), (active * hx).sum(axis=(0, 1))
    elif weighting == "depth":
        if depth is None:
            raise ValueError("weighting='depth' needs depth")
        d = _stack(depth, "depth")
        if d.shape != m.shape:
            raise ValueError("depth has the wrong shape")
        wgt = d * f
        num_u, num_w = (m * f * hy).sum(axis=(0, 1)), (m * f * hx).sum(axis=(0, 1))
    else:
        raise ValueError("weighting must be 'moved', 'cells' or 'depth'")
    den = wgt.sum(axis=(0, 1))
    safe = np.where(den > 0, den, 1.0)
    u = np.where(den > 0, num_u / safe, 0.0)
    w = np.where(den > 0, num_w / safe, 0.0)
    return VelocityProfiles(u=u, w=w, weight=den, weighting=weighting, n_steps=int(m.shape[0]))


@dataclass(frozen=True, eq=False)
class ExtremaVelocities(Result):
    """Velocities at the stripe extrema (paper Fig. 5c claims).

    ``u_crests``, ``u_troughs``: mean streamwise velocity at crest / trough columns;
    ``slowest_on_crests``: ``u_crests < u_troughs``;
    ``u_extrema``: sub-cell x of the local extrema of ``u`` (:func:`periodic_extrema`);
    ``w_at_u_extrema``: mean ``|w|`` there, interpolated (:func:`interp_periodic`);
    ``w_abs_max``: ``max |w|``; ``w_ratio = w_at_u_extrema / w_abs_max`` (small: the spanwise
    velocity vanishes at the extrema of ``u``);
    ``w_toward_crests``: when a ``profile`` is given, ``sum_x w(x) p'(x) / sum |w p'|`` in
    [-1, 1], + meaning spanwise motion up the cross-stream slope, toward the crests (the CA's
    reversed circulation), - toward the troughs (as in experiments); None otherwise;
    ``w_gradient_correlation``: :func:`gradient_correlation` of ``w`` with the profile (the Fig. 5
    case's criterion), None without a profile.
    """

    u_crests: float
    u_troughs: float
    slowest_on_crests: bool
    u_extrema: np.ndarray
    w_at_u_extrema: float
    w_abs_max: float
    w_ratio: float
    w_toward_crests: float | None
    w_gradient_correlation: float | None


def periodic_extrema(v, *, prominence=0.25) -> tuple[np.ndarray, np.ndarray]:
    """Sub-cell positions ``(minima, maxima)`` of the local extrema of a periodic profile ``v``:
    peaks of prominence ``>= prominence * ptp(v)``, each refined to the vertex of the parabola
    through it and its two neighbours (clipped to half a cell)."""
    v = np.asarray(v, float)
    n = v.size
    out = []
    for sgn in (-1.0, 1.0):
        t = np.concatenate([v, v, v]) * sgn
        idx, _ = find_peaks(t, prominence=prominence * np.ptp(v))
        idx = idx[(idx >= n) & (idx < 2 * n)]
        pos = []
        for i in idx:
            left, c, right = t[i - 1], t[i], t[i + 1]
            den = left - 2 * c + right
            off = 0.5 * (left - right) / den if den < 0 else 0.0
            pos.append(((i - n) + float(np.clip(off, -0.5, 0.5))) % n)
        out.append(np.asarray(pos))
    return out[0], out[1]


def interp_periodic(f, x) -> np.ndarray:
    """``f`` (periodic, on integer x) linearly interpolated at the positions ``x``."""
    f = np.asarray(f, float)
    x = np.asarray(x, float)
    n = f.size
    i = np.floor(x).astype(int) % n
    t = x - np.floor(x)
    return (1 - t) * f[i] + t * f[(i + 1) % n]


def gradient_correlation(w, profile) -> float:
    """Correlation coefficient of ``w(x)`` with the centred periodic slope ``p'(x) = (p(x+1) -
    p(x-1)) / 2`` of the depth profile: + the spanwise flow runs up the slope, toward the crests;
    0 when either is constant."""
    w = np.asarray(w, float)
    p = np.asarray(profile, float)
    grad = (np.roll(p, -1) - np.roll(p, 1)) / 2
    return float(np.corrcoef(w, grad)[0, 1]) if np.std(w) > 0 and np.std(grad) > 0 else 0.0


def velocity_at_extrema(u, w, crests, troughs, *, profile=None, prominence=0.25) -> ExtremaVelocities:
    """Compare velocity profiles at crests and troughs (Fig. 5c).

    ``u``, ``w``: 1-D profiles over x (periodic); ``crests``, ``troughs``: x indices (e.g. from
    :func:`~chuteflow.analysis.stripes.crests_and_troughs`). The extrema of ``u`` are its periodic
    local maxima and minima with prominence ``>= prominence * ptp(u)``. ``profile`` (optional,
    the cross-stream depth profile) gives the direction of the spanwise flow, with the centred
    periodic difference ``p'(x) = (p(x+1) - p(x-1)) / 2``.
    """
    u = np.asarray(u, float)
    w = np.asarray(w, float)
    if u.ndim != 1 or u.shape != w.shape:
        raise ValueError("u and w must be 1-D of equal length")
    cr = np.asarray(crests, int).ravel()
    tr = np.asarray(troughs, int).ravel()
    if cr.size == 0 or tr.size == 0:
        raise ValueError("need at least one crest and one trough")
    lo, hi = periodic_extrema(u, prominence=prominence) if np.ptp(u) > 0 else (np.array([]), np.array([]))
    ext = np.sort(np.concatenate([lo, hi]))
    wmax = float(np.abs(w).max())
    w_ext = float(np.abs(interp_periodic(w, ext)).mean()) if ext.size else float("nan")
    ratio = w_ext / wmax if (wmax > 0 and ext.size) else float("nan")
    toward = None
    if profile is not None:
        p = np.asarray(profile, float)
        if p.shape != u.shape:
            raise ValueError("profile must have the length of u")
        dp = 0.5 * (np.roll(p, -1) - np.roll(p, 1))
        den = np.sum(np.abs(w * dp))
        toward = float(np.sum(w * dp) / den) if den > 0 else 0.0
        corr = gradient_correlation(w, p)
    else:
        corr = None
    uc, ut = float(u[cr].mean()), float(u[tr].mean())
    return ExtremaVelocities(u_crests=uc, u_troughs=ut, slowest_on_crests=bool(uc < ut),
                             u_extrema=ext, w_at_u_extrema=w_ext, w_abs_max=wmax, w_ratio=ratio,
                             w_toward_crests=toward, w_gradient_correlation=corr)
