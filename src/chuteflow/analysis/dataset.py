"""Thin wrappers: run the analyses on an xarray Dataset as chuteflow writes it.

Expected layout: ``depth(time, y, x)``, ``height(time, y, x)``, ``base(y, x)``,
``solid(y, x)`` (bool or 0/1), optionally ``moved``, ``hop_x``, ``hop_y`` (time, y, x);
coordinate ``time`` = step number. Only numpy/scipy are used here; the Dataset is read through
its mapping interface (``ds[name].values``), so xarray is not imported.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._common import to_jsonable
from .bumps import bump_velocity, spacetime_diagram
from .chevrons import chevron_near_wall, chevron_track
from .lattice import lattice_vectors
from .roughness import roughness_growth, roughness_series
from .shocks import shock_position
from .slopes import slope_histogram
from .stripes import crests_and_troughs, measure_stripes, streamwise_mean_profile
from .velocity import velocity_at_extrema, velocity_profiles

__all__ = ["ANALYSES", "snapshot", "solid_mask", "times", "analyze_dataset"]

ANALYSES = ("slopes", "roughness", "bumps", "shock", "stripes", "velocity", "chevrons",
            "lattice")


def _values(ds, name):
    if name not in ds:
        raise KeyError(f"dataset has no variable {name!r}")
    return np.asarray(ds[name].values)


def times(ds) -> np.ndarray:
    """The ``time`` coordinate (step numbers), or 0..n-1 if absent."""
    if "time" in getattr(ds, "coords", {}):
        return np.asarray(ds["time"].values, dtype=float)
    return np.arange(_values(ds, "depth").shape[0], dtype=float)


def solid_mask(ds) -> np.ndarray | None:
    """``solid`` as a bool (y, x) array, or None if the dataset has none."""
    if "solid" not in ds:
        return None
    s = np.asarray(ds["solid"].values)
    if s.ndim == 3:  # tolerate a time axis
        s = s[-1]
    return s.astype(bool)


def snapshot(ds, name="depth", time=-1) -> np.ndarray:
    """One (y, x) field: ``ds[name]`` at time index ``time`` (negative counts from the end)."""
    v = _values(ds, name)
    return v[time] if v.ndim == 3 else v


def _window(ds, last):
    n = _values(ds, "depth").shape[0]
    return slice(max(0, n - int(last)), n) if last else slice(0, n)


def analyze_dataset(ds, what=None, *, time=-1, last=None, options=None) -> dict[str, Any]:
    """Run the named analyses and return ``{name: result.to_dict()}`` (JSON-ready).

    Parameters
    ----------
    ds : xarray.Dataset (or any mapping of name -> object with ``.values``).
    what : iterable of names from :data:`ANALYSES` (default: those the data allow).
    time : time index of the snapshot for single-field analyses (slopes, shock, stripes,
        chevrons, lattice).
    last : use only the last ``last`` time records for time-series analyses (roughness growth,
        bumps, velocity profiles, chevron track); default all.
    options : ``{name: {keyword: value}}`` passed to the underlying function, e.g.
        ``{"chevrons": {"wall": "right", "band": 30}}``.

    What each name runs: ``slopes`` :func:`slope_histogram` of ``height``; ``roughness``
    :func:`roughness_series` of ``depth`` and :func:`roughness_growth` against ``time``;
    ``bumps`` :func:`bump_velocity` of the :func:`spacetime_diagram` of ``depth`` with
    ``dt`` = the (uniform) spacing of ``time``; ``shock`` :func:`shock_position`; ``stripes``
    :func:`measure_stripes` and :func:`crests_and_troughs`; ``velocity``
    :func:`velocity_profiles` (needs ``moved``, ``hop_x``, ``hop_y``) and, with stripes,
    :func:`velocity_at_extrema`; ``chevrons`` :func:`chevron_near_wall` of the snapshot and
    :func:`chevron_track` over the window; ``lattice`` :func:`lattice_vectors`.
    """
    opts = {k: dict(v) for k, v in (options or {}).items()}
    unknown = set(opts) - set(ANALYSES)
    if unknown:
        raise ValueError(f"options for unknown analyses: {sorted(unknown)}")
    sol = solid_mask(ds)
    has_flow = all(n in ds for n in ("moved", "hop_x", "hop_y"))
    if what is None:
        what = [a for a in ANALYSES if a != "velocity" or has_flow]
        if sol is None or not sol.any():
            what = [a for a in what if a != "shock"]
        if _values(ds, "depth").shape[0] < 2:
            what = [a for a in what if a not in ("roughness", "bumps")]
    out: dict[str, Any] = {}
    win = _window(ds, last)
    t = times(ds)[win]
    depth_series = _values(ds, "depth")[win]
    for name in what:
        o = opts.get(name, {})
        if name == "slopes":
            field = snapshot(ds, "height" if "height" in ds else "depth", time)
            out[name] = slope_histogram(field, solid=sol, **o).to_dict()
        elif name == "roughness":
            det = o.pop("detrend_method", "plane")
            series = roughness_series(depth_series, detrend_method=det, solid=sol)
            res = {"times": t, "roughness": series}
            try:
                res["growth"] = roughness_growth(series, t, **o).to_dict()
            except ValueError as exc:
                res["growth"] = None
                res["growth_error"] = str(exc)
            out[name] = to_jsonable(res)
        elif name == "bumps":
            st = spacetime_diagram(depth_series, solid=sol)
            steps = np.diff(t)
            dt = float(steps.mean()) if steps.size else 1.0
            if steps.size and np.ptp(steps) > 1e-9 * max(dt, 1.0):
                raise ValueError("bumps: time records are not evenly spaced")
            out[name] = bump_velocity(st, dt=o.pop("dt", dt), **o).to_dict()
        elif name == "shock":
            if sol is None:
                raise ValueError("shock: dataset has no solid mask")
            out[name] = shock_position(snapshot(ds, "depth", time), sol, **o).to_dict()
        elif name == "stripes":
            d = snapshot(ds, "depth", time)
            ct_opts = {k: o.pop(k) for k in ("prominence", "distance", "periodic") if k in o}
            res = measure_stripes(d, solid=sol, **o).to_dict()
            ct = crests_and_troughs(streamwise_mean_profile(d, solid=sol), **ct_opts)
            res["crests"], res["troughs"] = ct.crests.tolist(), ct.troughs.tolist()
            out[name] = res
        elif name == "velocity":
            if not has_flow:
                raise ValueError("velocity: dataset lacks moved/hop_x/hop_y")
            wgt = o.pop("weighting", "moved")
            vp = velocity_profiles(_values(ds, "moved")[win], _values(ds, "hop_x")[win],
                                   _values(ds, "hop_y")[win], weighting=wgt,
                                   depth=depth_series if wgt == "depth" else None, solid=sol)
            res = vp.to_dict()
            prof = streamwise_mean_profile(depth_series.mean(axis=0), solid=sol)
            ct = crests_and_troughs(prof, **o)
            if ct.crests.size and ct.troughs.size:
                res["extrema"] = velocity_at_extrema(vp.u, vp.w, ct.crests, ct.troughs,
                                                     profile=prof).to_dict()
            out[name] = res
        elif name == "chevrons":
            o.setdefault("solid", sol)
            res = chevron_near_wall(snapshot(ds, "depth", time), **o).to_dict()
            if depth_series.shape[0] >= 2:
                try:
                    res["track"] = chevron_track(depth_series, times=t, **o).to_dict()
                except ValueError as exc:
                    res["track"] = None
                    res["track_error"] = str(exc)
            out[name] = res
        elif name == "lattice":
            out[name] = lattice_vectors(snapshot(ds, "depth", time), solid=sol, **o).to_dict()
        else:
            raise ValueError(f"unknown analysis {name!r}; choose from {ANALYSES}")
    return out
