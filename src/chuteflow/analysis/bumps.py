"""Travel velocity of surface bumps from a space-time diagram (paper Fig. 3c: upstream travel)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from ._common import Result, as_field, as_mask

__all__ = ["BumpVelocity", "spacetime_diagram", "bump_velocity"]


def spacetime_diagram(depth_series, *, solid=None) -> np.ndarray:
    """``S[t, y]``: the cross-stream (x) mean of ``depth[t, y, x]`` over fluid cells.

    Rows with no fluid cells are 0.
    """
    d = as_field(depth_series, name="depth_series", ndim=3)
    sol = as_mask(solid, d.shape[1:])
    w = (~sol).astype(float)
    n = w.sum(axis=1)
    return np.where(n > 0, (d * w).sum(axis=2) / np.maximum(n, 1), 0.0)


def _trig_interpolant(spec: np.ndarray, n: int):
    """Continuous band-limited interpolant ``c(tau)`` of a real periodic sequence from its rfft."""
    k = np.arange(spec.size)
    weight = np.full(spec.size, 2.0)
    weight[0] = 1.0
    if n % 2 == 0:
        weight[-1] = 1.0

    def c(tau: float) -> float:
        return float(np.sum(weight * (spec * np.exp(2j * np.pi * k * tau / n)).real) / n)

    return c


def _peak_lag(cross_spec: np.ndarray, n: int) -> float:
    """Lag in (-n/2, n/2] maximising the circular correlation whose rfft is ``cross_spec``."""
    corr = np.fft.irfft(cross_spec, n=n)
    k0 = int(np.argmax(corr))
    c = _trig_interpolant(cross_spec, n)
    res = minimize_scalar(lambda tau: -c(tau), bounds=(k0 - 1.0, k0 + 1.0), method="bounded",
                          options={"xatol": 1e-6})
    lag = float(res.x) if -res.fun >= corr[k0] else float(k0)
    lag = (lag + n / 2.0) % n - n / 2.0  # wrap into [-n/2, n/2)
    return lag


@dataclass(frozen=True, eq=False)
class BumpVelocity(Result):
    """Bump travel velocity.

    ``velocity`` (cells/step, + = downstream +y, - = upstream) from the peak of the
    cross-correlation summed over all successive row pairs; ``per_pair`` the velocity of each
    pair; ``spread`` the standard deviation of ``per_pair``; ``direction`` "upstream",
    "downstream" or "stationary" (``|velocity| <= stationary_tol``).
    """

    velocity: float
    direction: str
    per_pair: np.ndarray
    spread: float
    dt: float
    stationary_tol: float


def bump_velocity(spacetime, *, dt=1.0, stationary_tol=0.05) -> BumpVelocity:
    """Velocity of bumps in a space-time diagram ``spacetime[t, y]`` (periodic in y).

    Each row is made zero-mean; for successive rows ``a = S[t]``, ``b = S[t+1]`` the circular
    cross-correlation ``C(k) = sum_y a(y) b(y + k) = IFFT(conj(FFT a) FFT b)`` peaks at the
    shift ``k*`` with ``b(y) ~ a(y - k*)``. ``C`` is summed over all pairs, and ``k*`` refined
    below one cell by maximising the band-limited (trigonometric) interpolant of ``C``.
    ``velocity = k* / dt`` in cells per step, ``dt`` being the steps between rows.

    A shift is only defined modulo the length ``ny``: bumps must move less than ``ny / 2`` cells
    between rows. Negative velocity means travel upstream (toward row 0, -y).
    """
    s = as_field(spacetime, name="spacetime")
    if s.shape[0] < 2:
        raise ValueError("need at least two time rows")
    if dt <= 0:
        raise ValueError("dt must be positive")
    n = s.shape[1]
    s = s - s.mean(axis=1, keepdims=True)
    f = np.fft.rfft(s, axis=1)
    pair = np.conj(f[:-1]) * f[1:]
    total = _peak_lag(pair.sum(axis=0), n)
    per = np.array([_peak_lag(p, n) for p in pair]) / dt
    v = total / dt
    direction = "stationary" if abs(v) <= stationary_tol else ("upstream" if v < 0 else "downstream")
    return BumpVelocity(velocity=float(v), direction=direction, per_pair=per,
                        spread=float(per.std()), dt=float(dt), stationary_tol=float(stationary_tol))
