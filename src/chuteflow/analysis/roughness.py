"""Surface roughness and its growth rate (paper Fig. 3: bumps that grow)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._common import Result, as_field, as_mask

__all__ = ["GrowthFit", "detrend", "roughness", "roughness_series", "roughness_growth"]

_DETRENDS = ("none", "mean", "plane", "rows", "columns")


def detrend(field, *, method="plane", solid=None) -> np.ndarray:
    """Residual of ``field[y, x]`` after removing a trend, over fluid cells (solid cells -> 0).

    ``method``:
      * ``"none"``: nothing removed;
      * ``"mean"``: the mean;
      * ``"plane"``: the least-squares plane ``a + b x + c y`` (default; removes an incline);
      * ``"rows"``: the mean of each row y (the streamwise profile, keeps cross-stream variation);
      * ``"columns"``: the mean of each column x (the cross-stream profile, keeps streamwise
        variation).
    """
    f = as_field(field)
    sol = as_mask(solid, f.shape)
    fluid = ~sol
    if not fluid.any():
        raise ValueError("no fluid cells")
    r = f.copy()
    if method == "none":
        pass
    elif method == "mean":
        r -= f[fluid].mean()
    elif method == "plane":
        yy, xx = np.nonzero(fluid)
        a = np.column_stack([np.ones(yy.size), xx, yy]).astype(float)
        coef, *_ = np.linalg.lstsq(a, f[fluid], rcond=None)
        ny, nx = f.shape
        gy, gx = np.mgrid[0:ny, 0:nx]
        r -= coef[0] + coef[1] * gx + coef[2] * gy
    elif method in ("rows", "columns"):
        axis = 1 if method == "rows" else 0
        w = fluid.astype(float)
        n = w.sum(axis=axis, keepdims=True)
        mean = np.where(n > 0, (f * w).sum(axis=axis, keepdims=True) / np.maximum(n, 1), 0.0)
        r -= mean
    else:
        raise ValueError(f"method must be one of {_DETRENDS}, got {method!r}")
    r[sol] = 0.0
    return r


def roughness(depth_or_height, *, detrend_method="plane", solid=None) -> float:
    """RMS roughness ``sqrt(mean((Z - trend)^2))`` over fluid cells.

    The trend is removed by :func:`detrend` (default: the least-squares plane, so a tilted base
    or a mean incline does not count as roughness). Use ``detrend_method="rows"`` to measure only
    cross-stream structure, ``"columns"`` for only streamwise structure.
    """
    r = detrend(depth_or_height, method=detrend_method, solid=solid)
    fluid = ~as_mask(solid, r.shape)
    return float(np.sqrt(np.mean(r[fluid] ** 2)))


def roughness_series(fields, *, detrend_method="plane", solid=None) -> np.ndarray:
    """:func:`roughness` of each 2-D field of a (t, y, x) stack or sequence."""
    return np.array([roughness(f, detrend_method=detrend_method, solid=solid) for f in fields])


@dataclass(frozen=True, eq=False)
class GrowthFit(Result):
    """Exponential fit ``R(t) = prefactor * exp(rate * t)``.

    ``rate`` in 1/step (negative: decay); ``doubling_time = ln 2 / rate`` (inf if rate <= 0);
    ``r2`` is the coefficient of determination of the fit of ``ln R`` on ``t``;
    ``n_points`` the number of (positive) samples used.
    """

    rate: float
    prefactor: float
    r2: float
    doubling_time: float
    n_points: int


def roughness_growth(series, times=None, *, start=None, stop=None, floor=0.0) -> GrowthFit:
    """Exponential growth rate of a roughness series by a log-linear least-squares fit.

    ``ln R_i = ln A + sigma t_i`` fitted over samples with ``start <= t_i <= stop`` (both
    optional) and ``R_i > floor``; returns ``sigma`` as ``rate``.

    Parameters
    ----------
    series : 1-D array of roughness values.
    times : 1-D array of the same length (default ``0, 1, 2, ...``), e.g. step numbers.
    start, stop : optional time window of the fit (e.g. the linear-growth phase, before the
        bumps saturate).
    floor : samples at or below it are dropped (the logarithm needs positive values).
    """
    r = np.asarray(series, dtype=float).ravel()
    t = np.arange(r.size, dtype=float) if times is None else np.asarray(times, dtype=float).ravel()
    if t.shape != r.shape:
        raise ValueError("series and times differ in length")
    keep = np.isfinite(r) & np.isfinite(t) & (r > max(floor, 0.0))
    if start is not None:
        keep &= t >= start
    if stop is not None:
        keep &= t <= stop
    if keep.sum() < 2 or np.ptp(t[keep]) == 0:
        raise ValueError("need at least two positive samples at distinct times")
    tt, lr = t[keep], np.log(r[keep])
    rate, intercept = np.polyfit(tt, lr, 1)
    resid = lr - (intercept + rate * tt)
    ss = np.sum((lr - lr.mean()) ** 2)
    r2 = 1.0 - np.sum(resid**2) / ss if ss > 0 else 1.0
    dbl = float(np.log(2.0) / rate) if rate > 0 else float("inf")
    return GrowthFit(rate=float(rate), prefactor=float(np.exp(intercept)), r2=float(r2),
                     doubling_time=dbl, n_points=int(keep.sum()))
