"""The reading matrix (issue 11): each failing claim of the paper under every reading its text
allows, run with chuteflow's own sweep machinery (:func:`chuteflow.sweeps.sweep`).

A *reading* is a value of one of the options in :data:`OPTIONS` (the open points of the paper
listed in ``docs/model.md``). For each figure whose claims fail under the defaults (Fig. 2's text
claim, Figs. 4, 7 and 8) a sweep varies the readings that can plausibly interact (their full
product) and, one at a time, those that cannot; every cell of the matrix is one reading, its
measured numbers and, for each claim, whether it holds by the criterion of the figure's case
(:mod:`chuteflow.reproduction.fig2_4`, :mod:`chuteflow.reproduction.fig5_8`). Options that are
not in this build of chuteflow are reported as missing, never silently left out.

``chuteflow reproduce --readings`` writes ``readings.md`` and ``readings.json`` into the report
folder; ``fast=True`` is the CI-sized machinery test (tiny grids, few cells).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import time
from pathlib import Path

import numpy as np

from chuteflow.config.parameters import SECTIONS
from chuteflow.sweeps.measures import Measure, Record
from chuteflow.sweeps.spec import dim_name

#: every reading option of issue 11 and its values; :func:`values` puts the declared default first
OPTIONS = {
    "rules.stop_rule": ("axis", "total"),
    "rules.memory": ("corrected", "raw"),
    "rules.phi_reference": ("stall", "repose"),
    "boundary.inflow_rule": ("ghost", "held"),
    "rules.update": ("synchronous", "sequential"),
    "boundary.no_flux_rule": ("toward", "transverse"),
    "boundary.stress_free_rule": ("centre", "face"),
}
#: options that cannot change a figure (no edge of that kind in its presets): not run there
NOT_APPLICABLE = {"2": ("boundary.no_flux_rule", "boundary.stress_free_rule", "rules.memory", "rules.phi_reference",
                        "boundary.inflow_rule"),
                  "4": ("boundary.stress_free_rule",), "7": ("boundary.stress_free_rule",),
                  "8": ("boundary.stress_free_rule",)}
#: the options whose product is swept on Figs. 4 and 7 (they can interact); the rest one at a time
INTERACTING = ("rules.stop_rule", "rules.memory", "rules.phi_reference", "boundary.inflow_rule")


def values(key: str) -> tuple[str, ...]:
    """The values of a reading option, the default of ``config/parameters.py`` first (so the
    matrix follows a change of default without an edit here)."""
    section, name = key.split(".")
    field = SECTIONS[section].model_fields[name]
    default = getattr(field.default, "value", field.default)
    return (default, *(v for v in OPTIONS[key] if v != default))


def available() -> tuple[dict, list[str]]:
    """The options this build declares (``{key: values}``) and the keys it does not have."""
    have, missing = {}, []
    for key in OPTIONS:
        section, name = key.split(".")
        if SECTIONS[section].model_fields.get(name) is None:
            missing.append(key)
        else:
            have[key] = values(key)
    return have, missing


def _cells(have: dict, interacting: tuple[str, ...]) -> list[dict]:
    """The readings to run: the full product of the interacting options present, then each other
    option alone at its non-default values."""
    inter = [k for k in interacting if k in have]
    cells = [dict(zip(inter, vals)) for vals in itertools.product(*(have[k] for k in inter))]
    for k, vals in have.items():
        if k not in inter:
            cells += [{k: v} for v in vals[1:]]
    return cells


def _applicable(have: dict, figure: str) -> dict:
    return {k: v for k, v in have.items() if k not in NOT_APPLICABLE.get(figure, ())}


def _label(reading: dict) -> str:
    parts = [f"{k.split('.')[1]}={v}" for k, v in reading.items() if v != values(k)[0]]
    return ", ".join(parts) or "defaults"


#: folder of the sweep stores (None: temporary stores); a store that exists is resumed
_STORES: list[Path | None] = [None]


def _store(preset: str, vary: dict, overrides: list[str], measures) -> Path | None:
    if _STORES[0] is None:
        return None
    key = json.dumps([preset, vary, overrides, [m.name for m in measures]], sort_keys=True, default=str)
    return _STORES[0] / f"{preset}-{hashlib.sha1(key.encode()).hexdigest()[:12]}.zarr"


def _sweep_cells(preset: str, cells: list[dict], *, extra_vary: dict | None = None, overrides=(),
                 measures, workers: int, setup=None):
    """One sweep per distinct set of varied keys (``cells`` share keys in groups) and set-up
    (``setup(reading)``: extra overrides a reading needs); yields ``(reading, extra_values,
    point)`` for every point. ``workers`` = 0: the serial executor (no pool to start)."""
    from chuteflow.sweeps import sweep

    groups: dict[tuple, list[dict]] = {}
    for c in cells:
        extra = tuple(setup(c)) if setup else ()
        groups.setdefault((tuple(c), extra), []).append(c)
    for (keys, extra), group in groups.items():
        vary = {k: sorted({c[k] for c in group}, key=values(k).index) for k in keys}
        vary.update(extra_vary or {})
        ov = list(overrides) + list(extra)
        ds = sweep(preset, vary=vary, overrides=ov, measures=measures, out=_store(preset, vary, ov, measures),
                   executor="local" if workers else "serial", workers=workers or None, progress=False)
        evals = list(extra_vary.values()) if extra_vary else []
        for c in group:
            for combo in itertools.product(*evals) if evals else [()]:
                sel = dict(c) | dict(zip(extra_vary or {}, combo))
                pt = ds.sel({dim_name(k): v for k, v in sel.items()})
                if "seed" in pt.dims:
                    pt = pt.isel(seed=0)
                yield c, dict(zip(extra_vary or {}, combo)), pt


def _value(pt, name):
    v = pt[name].values
    v = v.item() if hasattr(v, "item") else v
    if isinstance(v, float) and math.isnan(v):
        return None
    return v


# ----------------------------------------------------------------------------- measures

def _fig4_wake(run) -> float:
    from chuteflow.reproduction.fig2_4 import _h0, _wake

    return _wake(run.depth, run.solid, _h0(run.config))


def _fig4_waves(run) -> int:
    from chuteflow.reproduction.fig2_4 import _point_front

    return _point_front(run)["waves"]


def _fig4_jump3(run) -> float:
    from chuteflow.reproduction.fig2_4 import _point_front

    return _point_front(run)["jump3"]


def _fig2_cutoffs(run) -> dict:
    # the Fig. 2 case's measures (analysis.slope_histogram, analysis.low_slopes)
    from chuteflow.analysis.slopes import low_slopes, slope_histogram

    cfg = run.config
    periodic = (cfg.boundary.top.value == "periodic", cfg.boundary.left.value == "periodic")
    h = slope_histogram(run.surface, periodic=periodic, solid=run.solid, quantile=0.995)
    low, low_extreme = low_slopes(run.surface, beta=cfg.rules.beta, periodic=periodic, solid=run.solid)
    return {"axis": h.axis_cutoff * cfg.rules.beta, "total": h.cutoff * cfg.rules.beta, "low": low,
            "low_extreme": low_extreme}


def _fig2_axis(run) -> float:
    return _fig2_cutoffs(run)["axis"]


def _fig2_total(run) -> float:
    return _fig2_cutoffs(run)["total"]


def _fig2_low(run) -> float:
    return _fig2_cutoffs(run)["low"]


def _fig2_low_extreme(run) -> float:
    return _fig2_cutoffs(run)["low_extreme"]


def _chevron_record(cfg) -> Record:
    """Depth snapshots at every step of ``run.output_steps`` (spaced by their common divisor)."""
    snaps = sorted(cfg.run.output_steps) or [cfg.run.steps]
    total = cfg.run.steps
    gaps = [total - s for s in snaps if s < total]
    every = math.gcd(*gaps) if gaps else None
    return Record(last=max(gaps) if gaps else 1, every=every)


def _fig7_series(run) -> str:
    """JSON of the most prominent chevron line at each snapshot: [angle, distance, lambda]."""
    from chuteflow.reproduction.fig5_8 import _chevrons, _dominant

    cfg = run.config
    out = []
    for s in sorted(cfg.run.output_steps):
        d = run.snapshots[s].depth
        t = _dominant(_chevrons(d, cfg))
        out.append(None if t is None else [round(t["angle"], 2), round(t["distance"], 2), bool(t["lam"])])
    return json.dumps(out)


def _fig8_lattice(run, at: int | None = None) -> str:
    from chuteflow.reproduction.fig5_8 import _lattice

    d = run.depth if at is None else run.snapshots[at].depth
    cross, stream = _lattice(d, periodic_x=run.config.boundary.left.value == "periodic")
    return json.dumps([round(cross.wavelength, 2), round(cross.power_fraction, 3),
                       round(stream.wavelength, 2), round(stream.power_fraction, 3), d.shape[0] - 10, d.shape[1]])


def _fig8_mid(run) -> str:
    return _fig8_lattice(run, at=min(run.config.run.output_steps))


# ----------------------------------------------------------------------------- the figures

def _fig2(fast: bool, have: dict, workers: int) -> list[dict]:
    # nu = 1 in Fig. 2: the memory readings coincide and there is no phi; the stop rule and the
    # update order are what can change the relaxed surface
    cells = _cells(_applicable(have, "2"), ("rules.stop_rule",))
    ov = [f"run.steps={600 if fast else 3000}"]
    ms = [Measure("axis_cutoff", _fig2_axis), Measure("total_cutoff", _fig2_total),
          Measure("low_fraction", _fig2_low), Measure("low_at_extremes", _fig2_low_extreme)]
    rows = []
    for c, _, pt in _sweep_cells("fig2", cells, overrides=ov, measures=ms, workers=workers):
        axis, total = _value(pt, "axis_cutoff"), _value(pt, "total_cutoff")
        low, ext = _value(pt, "low_fraction"), _value(pt, "low_at_extremes")
        rows.append({"figure": "2", "reading": c, "setup": "preset fig2",
                     "measured": {"axis_cutoff_over_inv_beta": _r(axis), "total_cutoff_over_inv_beta": _r(total),
                                  "low_fraction": _r(low), "low_at_extremes": _r(ext)},
                     "claims": {"axis cut-off at 1/beta": _ok(axis, lambda a: abs(a - 1) <= 0.05),
                                "total slope below 1/beta (text)": _ok(total, lambda t: t <= 1.05),
                                "low slopes in valleys and near peaks": bool(
                                    low is not None and low > 0.02 and ext > 0.6)}})
    return rows


def _fig4(fast: bool, have: dict, workers: int) -> list[dict]:
    from chuteflow.reproduction.fig2_4 import _MOVING_RECORD, REGIMES4, _sweep_regime, _sweep_standoff, _thresholds

    cells = _cells(_applicable(have, "4"), INTERACTING)
    if fast:
        ov = ["grid.nx=60", "grid.ny=60", "obstacle.length=12", "obstacle.width=9", "run.steps=800"]
        phis = [1.04, 1.09, 1.16]
        cells = cells[:2]
    else:
        ov = []
        phis = [1.0, 1.04, 1.06, 1.08, 1.09, 1.10, 1.12, 1.13, 1.16, 1.2]
    ms = [Measure("regime", _sweep_regime, kind="str", categories=REGIMES4, record=_MOVING_RECORD),
          Measure("standoff", _sweep_standoff), Measure("waves", _fig4_waves, kind="int"),
          Measure("wake", _fig4_wake), Measure("jump3", _fig4_jump3), Measure("base_slope", _base_slope)]
    by_reading: dict[str, dict] = {}
    inter = [c for c in cells if set(c) <= set(INTERACTING)]
    alone = [c for c in cells if c not in inter]
    # the options that cannot interact run alone on a coarser phi grid (the CPU budget of the
    # full matrix); it still holds 1.08, 1.09 and 1.13, the claim's thresholds
    coarse = phis if fast else [1.04, 1.08, 1.09, 1.13, 1.2]
    for group, grid in ((inter, phis), (alone, coarse)):
        for c, extra, pt in _sweep_cells("fig4", group, extra_vary={"rules.phi": grid}, overrides=ov, measures=ms,
                                         workers=workers):
            e = by_reading.setdefault(json.dumps(c), {"reading": c, "sweep": []})
            e["sweep"].append([extra["rules.phi"], str(_value(pt, "regime")), _value(pt, "standoff"),
                               _value(pt, "waves"), _r(_value(pt, "wake")), _r(_value(pt, "base_slope"))])
    pyr = {}
    for c, _, pt in _sweep_cells("fig4_pyramid", cells, extra_vary={"rules.phi": [1.09]}, overrides=ov,
                                 measures=ms, workers=workers):
        pyr[json.dumps(c)] = (str(_value(pt, "regime")), _value(pt, "standoff"), _r(_value(pt, "jump3")))
    rows = []
    for key, e in by_reading.items():
        sw = sorted(e["sweep"])
        at = next(r for r in sw if abs(r[0] - 1.09) < 1e-9)
        lo, hi = _thresholds([r[0] for r in sw], [r[1] for r in sw])
        p_reg, p_so, p_jump = pyr[key]
        h0 = 10.0
        rows.append({"figure": "4", "reading": e["reading"], "setup": "preset fig4" + (" (tiny)" if fast else ""),
                     "measured": {"at_1.09": f"{at[1]} ({at[2]:.0f})", "waves_1.09": at[3], "wake_1.09": at[4],
                                  "base_slope_1.09": at[5],
                                  "first_non_subsonic": lo, "first_attached": hi,
                                  "pyramid_1.09": f"{p_reg} ({p_so:.0f}), jump {p_jump}",
                                  "sweep": " ".join(f"{r[0]}:{r[1][:3]}" for r in sw)},
                     "claims": {"detached at 1.09": at[1] == "detached",
                                "waves inside": bool(at[1] == "detached" and at[3] >= 1),
                                "expansion fan": bool(at[4] is not None and at[4] < 0.5),
                                "subsonic below ~1.08": bool(lo is not None and abs(lo - 1.08) <= 0.025),
                                "attached above ~1.13": bool(hi is not None and abs(hi - 1.13) <= 0.035),
                                "pyramid shocks": bool(p_reg in ("detached", "attached") and p_jump is not None
                                                       and p_jump >= 0.2 * h0)}})
    return rows


def _base_slope(run) -> float:
    """The base slope the point's phi resolved to (h.u./cell)."""
    return float(run.model.config.rules.base_slope)


def _fig7_inlet(reading: dict) -> list[str]:
    """The Fig. 6-7 inlet ("a constant height of 10" over a bed 50 deep) is read as a head of 10
    above row 0's surface (``inflow_gradient``); held, it is row 0 kept 10 above the bed: a
    height of 60 above its base."""
    if reading.get("boundary.inflow_rule") == "held":
        return ["boundary.top=inflow_height", "boundary.inflow_height=60"]
    return []


def _fig7(fast: bool, have: dict, workers: int) -> list[dict]:
    from chuteflow.config import load_config
    from chuteflow.reproduction.fig5_8 import PAPER_ANGLES, THRESHOLDS

    cells = _cells(_applicable(have, "7"), INTERACTING)
    if fast:
        ov = ["grid.nx=40", "grid.ny=60", "initial.notch_length=8", "run.steps=600", "run.output_steps=[200, 400, 600]"]
        cells = cells[:2]
    else:
        ov = ["grid.nx=100"]
    cfg = load_config("fig7", overrides=ov)
    ms = [Measure("chevrons", _fig7_series, kind="str", record=_chevron_record(cfg))]
    rows = []
    tol = THRESHOLDS["angle_tolerance_deg"]
    for c, _, pt in _sweep_cells("fig7", cells, overrides=ov, measures=ms, workers=workers, setup=_fig7_inlet):
        raw = _value(pt, "chevrons")
        series = json.loads(raw) if raw else []
        found = bool(series) and all(s is not None for s in series)
        ang = [s[0] for s in series] if found else []
        dist = [s[1] for s in series] if found else []
        rows.append({"figure": "7", "reading": c, "setup": f"preset fig7, {cfg.grid.nx} wide",
                     "measured": {"angles_deg": " / ".join(f"{s[0]:.2f}{'L' if s[2] else 'V'}" if s else "-"
                                                          for s in series) or str(pt["error"].values),
                                  "distances": " / ".join(f"{s[1]:.1f}" if s else "-" for s in series)},
                     "claims": {"angle falls": bool(found and all(a > b for a, b in zip(ang, ang[1:]))),
                                "distance grows": bool(found and all(a < b for a, b in zip(dist, dist[1:]))),
                                "angles beside the paper's": bool(found and len(ang) == 3 and all(
                                    abs(a - p) <= tol for a, p in zip(ang, PAPER_ANGLES)))}})
    return rows


#: Fig. 8's caption gives neither boundaries, initial state nor duration: the set-ups tried
FIG8_SETUPS = {
    "notched no-slip chute (preset)": [],
    "periodic X, flat bed, initial noise 10": ["boundary.left=periodic", "boundary.right=periodic",
                                               "initial.wall_notches=0", "initial.noise=10"],
    "periodic X, rough bottom, initial noise 30": ["boundary.left=periodic", "boundary.right=periodic",
                                                   "initial.wall_notches=0", "initial.noise=30",
                                                   "rules.rough_bottom=true"],
}


def _fig8(fast: bool, have: dict, workers: int) -> list[dict]:
    from chuteflow.reproduction.fig5_8 import THRESHOLDS

    cells = _cells(_applicable(have, "8"), INTERACTING)
    steps = (300, 600) if fast else (2000, 5000)
    base = [f"run.steps={steps[1]}", f"run.output_steps=[{steps[0]}]"] + (["grid.nx=40", "grid.ny=40"] if fast else [])
    setups = dict(list(FIG8_SETUPS.items())[:1]) if fast else FIG8_SETUPS
    if fast:
        cells = cells[:2]
    T = THRESHOLDS["lattice_power_fraction"]
    rows = []
    for name, extra in setups.items():
        ms = [Measure("lattice_end", _fig8_lattice, kind="str"),
              Measure("lattice_mid", _fig8_mid, kind="str", record=Record(last=steps[1] - steps[0], every=None))]
        for c, _, pt in _sweep_cells("fig8", cells, overrides=base + extra, measures=ms, workers=workers,
                                     setup=_fig7_inlet):
            for tag, at in (("lattice_mid", steps[0]), ("lattice_end", steps[1])):
                raw = _value(pt, tag)
                if not raw:
                    rows.append({"figure": "8", "reading": c, "setup": f"{name}, {at} steps",
                                 "measured": {"error": str(pt["error"].values)}, "claims": {"lattice": False}})
                    continue
                cw, cf, sw, sf, nyi, nxi = json.loads(raw)
                ok = cf >= T and sf >= T and cw <= nxi / 3 and sw <= nyi / 3
                rows.append({"figure": "8", "reading": c, "setup": f"{name}, {at} steps",
                             "measured": {"cross": f"{cw} cells / {cf}", "stream": f"{sw} cells / {sf}"},
                             "claims": {"lattice": bool(ok)}})
    return rows


FIGURES = {"2": _fig2, "4": _fig4, "7": _fig7, "8": _fig8}


# ----------------------------------------------------------------------------- the experiments that explain

def _overrides(reading: dict) -> list[str]:
    return [f"{k}={v}" for k, v in reading.items()]


def lateral_slopes(depth, solid, h0: float) -> list[dict]:
    """Row by row through the Fig. 4 deposit (the disturbed zone, deeper than 1.05 h0, from its
    upstream edge on the centreline to the apex row): the steepest cross-stream surface slope of
    the deposit's cells (the base is level across a row, so it is the depth's). A cell turns
    sideways only if ``int(beta * v_x) != 0``, i.e. a lateral slope of at least the stall slope
    ``nu/beta`` under the memory of Eq. (4)."""
    from chuteflow.analysis.shocks import centreline_profile

    prof = centreline_profile(depth, solid)
    tip = int(prof.tip_y)
    d = prof.depth[:tip]
    k = tip
    while k > 0 and d[k - 1] > 1.05 * h0:
        k -= 1
    out = []
    for y in range(k, tip):
        row, sol = depth[y], solid[y]
        dep = (row > 1.05 * h0) & ~sol
        grad = np.zeros_like(row)
        both = ~sol[1:] & ~sol[:-1]
        diff = np.where(both, np.abs(np.diff(row)), 0.0)
        grad[1:] = np.maximum(grad[1:], diff)
        grad[:-1] = np.maximum(grad[:-1], diff)
        out.append({"row": y, "cells": int(dep.sum()), "max_lateral": float(grad[dep].max()) if dep.any() else 0.0})
    return out


def fig4_lateral(reading: dict, *, fast: bool) -> dict:
    """The Fig. 4 limit-of-model experiment at phi 1.09 under ``reading``: the lateral slopes of
    the deposit row by row against the slope a sideways hop needs."""
    from chuteflow.reproduction.fig2_4 import _fig4_run, _h0

    m, cls = _fig4_run("fig4", 1.09, fast=fast, overrides=_overrides(reading))
    r = m.config.rules
    rows = lateral_slopes(m.state.depth(), m.state.solid, _h0(m.config))
    return {"reading": reading, "regime": cls["regime"], "standoff": cls["standoff"],
            "nu_over_beta": r.nu / r.beta, "inv_beta": 1 / r.beta, "rows": rows,
            "rows_reaching_nu_over_beta": sum(x["max_lateral"] >= r.nu / r.beta for x in rows),
            "max_lateral": max((x["max_lateral"] for x in rows), default=0.0)}


def fig7_phi(reading: dict, *, fast: bool, workers: int) -> list[dict]:
    """The closest reproduction of Fig. 7 (never counted as holding: the caption says phi 1.01):
    the same chute at higher phi under ``reading``, the most prominent chevron line at the
    caption's snapshots, to find the phi at which a falling Lambda angle appears."""
    from chuteflow.config import load_config

    ov = (["grid.nx=40", "grid.ny=60", "initial.notch_length=8", "run.steps=600", "run.output_steps=[200, 400, 600]"]
          if fast else ["grid.nx=100"])
    phis = [1.01, 1.03] if fast else [1.01, 1.02, 1.03, 1.04, 1.05]
    ms = [Measure("chevrons", _fig7_series, kind="str", record=_chevron_record(load_config("fig7", overrides=ov)))]
    out = []
    for c, extra, pt in _sweep_cells("fig7", [reading], extra_vary={"rules.phi": phis}, overrides=ov, measures=ms,
                                     workers=workers, setup=_fig7_inlet):
        series = json.loads(_value(pt, "chevrons") or "[]")
        found = bool(series) and all(x is not None for x in series)
        falls = found and all(x[2] for x in series) and all(a[0] > b[0] for a, b in zip(series, series[1:]))
        out.append({"reading": c, "phi": extra["rules.phi"], "series": series, "lambda_angle_falls": bool(falls)})
    return out


def _best(rows: list[dict], figure: str) -> dict:
    """The reading of ``figure`` with the most claims held (the defaults on a tie)."""
    cand = [r for r in rows if r["figure"] == figure]
    return max(cand, key=lambda r: (sum(r["claims"].values()), -len(_label(r["reading"]))))


def best_pictures(result: dict, out: Path, *, fast: bool) -> dict:
    """One picture per figure of its best reading (most claims held), written into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from chuteflow.config import load_config
    from chuteflow.model import Model
    from chuteflow.resolve import resolve_config
    from chuteflow.plotting import depth_map, save_figure
    from chuteflow.reproduction.fig2_4 import _fig4_run, _h0
    from chuteflow.reproduction.fig5_8 import _surface_image

    out = Path(out)
    images = {}
    figs = {r["figure"] for r in result["rows"]}
    if "4" in figs:
        best = _best(result["rows"], "4")
        fig, axs = plt.subplots(1, 2, figsize=(10.4, 4.6))
        runs = [(name, *_fig4_run(name, 1.09, fast=fast, overrides=_overrides(best["reading"])))
                for name in ("fig4", "fig4_pyramid")]
        # one colour scale up to the deepest open cell of both runs: the deposit does not saturate
        top = max(float(m.state.depth()[~m.state.solid].max()) for _, m, _ in runs)
        for ax, (name, m, cls) in zip(axs, runs):
            h0 = _h0(m.config)
            depth_map(ax, m.state.depth(), solid=m.state.solid, vmin=0, vmax=top, contours=[1.05 * h0, 2 * h0],
                      title=f"{name}, phi 1.09: {cls['regime']} (standoff {cls['standoff']:.0f})\n"
                            f"{_label(best['reading'])}\ndepth, contours 1.05 and 2 x inlet depth")
            ax.title.set_fontsize(8)
        images["4"] = str(save_figure(fig, out / "readings_fig4_best.png", dpi=80))
        plt.close(fig)
    if "7" in figs:
        best = _best(result["rows"], "7")
        ov = (["grid.nx=40", "grid.ny=60", "initial.notch_length=8", "run.steps=600",
               "run.output_steps=[200, 400, 600]"] if fast else ["grid.nx=100"]) + _overrides(best["reading"]) \
            + _fig7_inlet(best["reading"])
        m = Model(resolve_config(load_config("fig7", overrides=ov)))
        panels = []
        for s in sorted(m.config.run.output_steps):
            m.step(s - m.state.step)
            panels.append((f"{s} steps", m.state.depth()[:, : m.config.grid.nx // 4]))
        images["7"] = str(_surface_image(out / "readings_fig7_best.png", panels, vert_exag=4.0,
                                         suptitle=f"Fig. 7 set-up, {_label(best['reading'])}: near the left wall"))
    if "8" in figs:
        best = _best(result["rows"], "8")
        setup, _, steps = best["setup"].rpartition(", ")
        ov = FIG8_SETUPS.get(setup, []) + [f"run.steps={int(steps.split()[0])}"] + \
            (["grid.nx=40", "grid.ny=40"] if fast else []) + _overrides(best["reading"]) + _fig7_inlet(best["reading"])
        m = Model(resolve_config(load_config("fig8", overrides=ov)))
        m.step(m.config.run.steps)
        d = m.state.depth()
        images["8"] = str(_surface_image(out / "readings_fig8_best.png", [("depth (relief)", d)], view3d=("depth", d),
                                         vert_exag=2.0, suptitle=f"Fig. 8, {best['setup']}, {_label(best['reading'])}"))
    return images


def _r(v, nd=3):
    return None if v is None else round(float(v), nd)


def _ok(v, f) -> bool:
    return bool(v is not None and f(v))


# ----------------------------------------------------------------------------- the matrix

def reading_matrix(*, fast: bool = False, figures=None, workers: int | None = None, store: Path | None = None) -> dict:
    """Run the matrix; returns ``{"rows": [...], "missing": [...], "elapsed_s": ..., ...}``.
    ``workers``: processes of the local pool (default 2; 0, the fast default: serial).
    ``store``: a folder for the sweep stores (an interrupted matrix resumes from them)."""
    have, missing = available()
    _STORES[0] = Path(store) if store is not None else None
    workers = (0 if fast else 2) if workers is None else workers
    t0 = time.perf_counter()
    rows, timing = [], {}
    for fig in figures or FIGURES:
        t1 = time.perf_counter()
        rows += FIGURES[fig](fast, have, workers)
        timing[fig] = round(time.perf_counter() - t1, 1)
    why = {}
    if "4" in (figures or FIGURES):
        why["fig4_lateral"] = [fig4_lateral({}, fast=fast)]
        best = _best(rows, "4")["reading"]
        if _label(best) != "defaults":
            why["fig4_lateral"].append(fig4_lateral(best, fast=fast))
    if "7" in (figures or FIGURES):
        best = _best(rows, "7")["reading"]
        why["fig7_phi"] = fig7_phi(best if _label(best) != "defaults" else {k: v[0] for k, v in have.items()
                                                                             if k in INTERACTING},
                                   fast=fast, workers=workers)
    return {"rows": rows, "why": why, "options": {k: list(v) for k, v in have.items()}, "missing": missing,
            "fast": fast, "elapsed_s": round(time.perf_counter() - t0, 1), "elapsed_by_figure_s": timing,
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def matrix_markdown(result: dict, *, command: str = "chuteflow reproduce --readings") -> str:
    """The matrix as markdown: one table per figure, a row per reading (and set-up)."""
    lines = [f"# Reading matrix (issue 11){' — fast, machinery test only' if result['fast'] else ''}", "",
             f"`{command}`, {result['date']}, {result['elapsed_s']:.0f} s "
             f"(per figure: {', '.join(f'Fig. {k} {v:.0f} s' for k, v in result['elapsed_by_figure_s'].items())}).",
             "Options swept: " + ", ".join(f"`{k}` ({' / '.join(v)})" for k, v in result["options"].items()) + ".",
             "Missing from this build (not run): " + (", ".join(f"`{k}`" for k in result["missing"]) or "none") + ".",
             "Not run where they cannot act: " + "; ".join(
                 f"Fig. {f}: " + ", ".join(f"`{k}`" for k in ks) for f, ks in NOT_APPLICABLE.items()) + " (Fig. 2 has "
             "nu = 1, no phi, no inlet and periodic edges; no preset of Figs. 4, 7, 8 has a stress_free edge).",
             "Each cell: the measured number, and for each claim **yes** (holds) or no.", ""]
    for fig in dict.fromkeys(r["figure"] for r in result["rows"]):
        rows = [r for r in result["rows"] if r["figure"] == fig]
        mkeys = list(dict.fromkeys(k for r in rows for k in r["measured"]))
        ckeys = list(dict.fromkeys(k for r in rows for k in r["claims"]))
        lines += [f"## Fig. {fig}", "", "| reading | set-up | " + " | ".join(mkeys) + " | " + " | ".join(ckeys) + " | held |",
                  "|" + "---|" * (3 + len(mkeys) + len(ckeys))]
        for r in rows:
            held = sum(r["claims"].values())
            lines.append(f"| {_label(r['reading'])} | {r['setup']} | "
                         + " | ".join(str(r["measured"].get(k, "")) for k in mkeys) + " | "
                         + " | ".join("**yes**" if r["claims"].get(k) else "no" for k in ckeys)
                         + f" | {held}/{len(r['claims'])} |")
        lines.append("")
    for e in result.get("why", {}).get("fig4_lateral", []):
        lines += [f"## Fig. 4: lateral slope on the deposit, row by row ({_label(e['reading'])}, phi 1.09)", "",
                  f"Regime {e['regime']} (standoff {e['standoff']:.0f}); a sideways hop needs a lateral slope of "
                  f"nu/beta = {e['nu_over_beta']:.3f} (1/beta = {e['inv_beta']:.3f}); "
                  f"{e['rows_reaching_nu_over_beta']} of {len(e['rows'])} deposit rows reach it, the steepest "
                  f"lateral slope is {e['max_lateral']:.3f} h.u./cell.", "",
                  "| row | deposit cells | steepest lateral slope | / (nu/beta) |", "|---|---|---|---|"]
        step = max(1, len(e["rows"]) // 12)
        for x in e["rows"][::step]:
            lines.append(f"| {x['row']} | {x['cells']} | {x['max_lateral']:.3f} | {x['max_lateral'] / e['nu_over_beta']:.2f} |")
        lines.append("")
    if result.get("why", {}).get("fig7_phi"):
        e = result["why"]["fig7_phi"]
        lines += [f"## Fig. 7: the closest reproduction, beyond the caption's phi 1.01 ({_label(e[0]['reading'])})", "",
                  "Not counted as holding: the caption says phi 1.01. The most prominent line (angle deg, L = Lambda, "
                  "V = V-leaning; distance cells) at the caption's snapshots.", "",
                  "| phi | snapshots | Lambda angle falls |", "|---|---|---|"]
        for x in e:
            snap = " / ".join(f"{v[0]:.2f}{'L' if v[2] else 'V'} ({v[1]:.1f})" if v else "-" for v in x["series"])
            lines.append(f"| {x['phi']} | {snap} | {'yes' if x['lambda_angle_falls'] else 'no'} |")
        lines.append("")
    if result.get("images"):
        lines += ["## Pictures of the best reading per figure", ""]
        lines += [f"* Fig. {k}: `{Path(v).name}`" for k, v in result["images"].items()]
    return "\n".join(lines)


def write_matrix(result: dict, out: Path, *, command: str) -> dict[str, Path]:
    from chuteflow.reproduction.report import _atomic_write

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    md, js = out / "readings.md", out / "readings.json"
    try:
        result["images"] = best_pictures(result, out, fast=bool(result["fast"]))
    except Exception as exc:  # pictures are a courtesy; the matrix does not depend on them
        result["images_error"] = f"{type(exc).__name__}: {exc}"
    _atomic_write(md, matrix_markdown(result, command=command) + "\n")
    _atomic_write(js, json.dumps(result, indent=1, default=str) + "\n")
    return {"readings.md": md, "readings.json": js}
