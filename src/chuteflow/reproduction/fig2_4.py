"""Cases "2", "3", "4": angle of repose, flow at increasing inclination, flow past a wedge.

Every ``holds`` below is computed from the measured number against the criterion stated in
the claim; the criteria and the calibration choices are documented in ``docs/reproduction.md``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from chuteflow.config import load_config
from chuteflow.model import Model
from chuteflow.reproduction.base import CaseResult, Claim, register_case

# ----------------------------------------------------------------------------- helpers


def _save_png(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80, bbox_inches="tight")
    return path


def _figure(ncols: int, size=(4.0, 3.6)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(size[0] * ncols, size[1]))
    return fig, [fig.add_subplot(1, ncols, k + 1) for k in range(ncols)]


def _f(x, nd=4):
    return None if x is None else round(float(x), nd)


# ----------------------------------------------------------------------------- Fig. 2


@register_case("2", "Relaxation to the angle of repose: the slope histogram is cut off at 1/beta")
def run_fig2(out_dir: Path, *, fast: bool = False, overrides=()) -> CaseResult:
    from chuteflow.analysis.slopes import cell_slopes

    t0 = time.perf_counter()
    steps = 600 if fast else 3000
    cfg = load_config("fig2", overrides=[f"run.steps={steps}", *overrides])
    m = Model(cfg)
    beta = cfg.rules.beta
    periodic = (cfg.boundary.top.value == "periodic", cfg.boundary.left.value == "periodic")

    def stats(z):
        sy, sx, total = cell_slopes(z, periodic=periodic, solid=m.state.solid)
        comp = np.maximum(sy, sx)
        return comp, total

    z0 = m.state.surface()
    comp0, total0 = stats(z0)
    m.step(cfg.run.steps)
    z1 = m.state.surface()
    comp1, total1 = stats(z1)
    crit = 1.0 / beta
    q = 0.995
    cut_comp0, cut_comp = float(np.quantile(comp0, q)), float(np.quantile(comp1, q))
    cut_total = float(np.quantile(total1, q))
    # cells flatter than half the critical slope: are they at peaks and in valleys?
    low = comp1 < 0.5 * crit
    lo_q, hi_q = np.quantile(z1, [0.25, 0.75])
    extreme = (z1 <= lo_q) | (z1 >= hi_q)
    frac_low = float(low.mean())
    frac_low_extreme = float(extreme[low].mean()) if low.any() else 0.0

    claims = [
        Claim("2", "the slope histogram is cut off at a critical slope 1/beta (steepest axis slope, Eq. 3)",
              "max slope = 1/beta = %.3g" % crit,
              {"cutoff_q995": _f(cut_comp), "cutoff_over_inv_beta": _f(cut_comp * beta), "initial_q995": _f(cut_comp0)},
              bool(abs(cut_comp * beta - 1.0) <= 0.05 and cut_comp0 > 1.2 * crit),
              "99.5% quantile of max(s_X, s_Y) after the run, within 5% of 1/beta, from an initial surface "
              "steeper than 1.2/beta"),
        Claim("2", "flow stops when the *total* slope |s_X| + |s_Y| falls below 1/beta (section 2, text)",
              "total slope <= 1/beta",
              {"total_cutoff_q995": _f(cut_total), "total_cutoff_over_inv_beta": _f(cut_total * beta)},
              bool(cut_total * beta <= 1.05),
              "Eq. (3) stops each axis separately (k = int(beta * slope) per axis), so the total slope is cut "
              "off near 2/beta, not 1/beta: the text and the equations disagree"),
        Claim("2", "slopes below the critical one remain, in valleys and near peaks",
              "lower slopes present at extrema",
              {"fraction_below_half_critical": _f(frac_low), "of_which_in_top_or_bottom_quartile": _f(frac_low_extreme)},
              bool(frac_low > 0.02 and frac_low_extreme > 0.6),
              "cells with slope < 0.5/beta: more than 2% of the surface, and more than 60% of them in the "
              "highest or lowest quartile of height (50% by chance)"),
    ]
    images = {}
    try:
        fig, (a1, a2) = _figure(2)
        im = a1.imshow(z1, cmap="terrain", origin="upper")
        a1.set_title(f"surface after {cfg.run.steps} steps")
        fig.colorbar(im, ax=a1)
        bins = np.linspace(0, max(comp0.max(), total1.max()) * 1.02, 60)
        a2.hist(comp0.ravel(), bins=bins, alpha=0.4, label="initial, max(s_X,s_Y)")
        a2.hist(comp1.ravel(), bins=bins, alpha=0.7, label="relaxed, max(s_X,s_Y)")
        a2.hist(total1.ravel(), bins=bins, histtype="step", color="k", label="relaxed, |s_X|+|s_Y|")
        a2.axvline(crit, color="r", ls="--", label="1/beta")
        a2.legend(fontsize=7)
        a2.set_xlabel("slope (h.u./cell)")
        images["Fig. 2: relaxed surface and slope histograms"] = _save_png(fig, Path(out_dir) / "fig2.png")
    except Exception:  # images are a courtesy; claims do not depend on them
        pass
    return CaseResult("2", "Angle of repose (Fig. 2)", claims, images,
                      notes=f"{cfg.grid.nx}x{cfg.grid.ny}, {cfg.run.steps} steps, beta={beta}, alpha={cfg.rules.alpha}, delta={cfg.rules.delta}",
                      elapsed_s=time.perf_counter() - t0)


# ----------------------------------------------------------------------------- Fig. 3


def _fig3_run(name: str, *, fast: bool, overrides) -> dict:
    from chuteflow.analysis.bumps import bump_velocity
    from chuteflow.analysis.roughness import roughness, roughness_growth

    early, every = 120, 1
    settle = 400 if fast else 1200
    window = 300 if fast else 600
    cfg = load_config(name, overrides=list(overrides))
    m = Model(cfg)
    depth0 = float(m.state.depth().mean())
    rs, ts = [], []
    for _ in range(early // every):
        m.step(every)
        rs.append(roughness(m.state.depth()))
        ts.append(m.state.step)
    m.step(settle)
    r_mid = roughness(m.state.depth())
    st, diag, flux, moved = [], {}, 0.0, 0.0
    for _ in range(window):
        m.step(1, diagnostics=diag)
        st.append(m.state.depth().mean(axis=1))
        flux += float((diag["moved"] * diag["hop_y"]).sum())
        moved += float(diag["moved"].sum())
    d_end = m.state.depth()
    r_end = roughness(d_end)
    # growth phase: from the start until the roughness first reaches half its early maximum
    rsa = np.asarray(rs)
    half = np.nonzero(rsa >= 0.5 * rsa.max())[0]
    stop = ts[max(int(half[0]) if half.size else len(ts) - 1, 3)]
    try:
        growth = roughness_growth(rs, ts, stop=stop, floor=1e-9).rate
    except ValueError:
        growth = 0.0
    st = np.array(st)
    bv = bump_velocity(st, dt=1.0)
    return {"cfg": cfg, "g0": cfg.rules.g0, "growth": growth, "r_early": rs[-1], "r_mid": r_mid, "r_end": r_end,
            "rel_rough": r_end / max(depth0, 1e-12), "bump_velocity": bv.velocity, "bump_dir": bv.direction,
            "grain_speed": flux / moved if moved else 0.0, "flux": flux / window / d_end.size / 2**24,
            "depth": d_end, "spacetime": st}


@register_case("3", "Flow at increasing inclination: smooth, stationary bumps, upstream-travelling bumps")
def run_fig3(out_dir: Path, *, fast: bool = False, overrides=()) -> CaseResult:
    t0 = time.perf_counter()
    r = {k: _fig3_run(f"fig3{k}", fast=fast, overrides=overrides) for k in "abc"}
    a, b, c = r["a"], r["b"], r["c"]
    tol = 0.05  # cells/step: the bump_velocity default of chuteflow.analysis
    smooth_max = 0.1  # rms roughness / mean depth
    claims = [
        Claim("3", "g0 = 1: smooth steady flow", "smooth surface, steady",
              {"flux": _f(a["flux"]), "rms_over_depth": _f(a["rel_rough"]), "rms_mid": _f(a["r_mid"]), "rms_end": _f(a["r_end"])},
              bool(a["flux"] > 0 and a["rel_rough"] < smooth_max and a["r_end"] < 1.5 * a["r_mid"] + 1e-9),
              f"flows (flux > 0), rms roughness < {smooth_max} x mean depth, not growing between mid-run and end"),
        Claim("3", "g0 = 3: small bumps grow", "bumps grow",
              {"growth_rate_per_step": _f(b["growth"], 5), "rms_over_depth": _f(b["rel_rough"])},
              bool(b["growth"] > 0 and b["rel_rough"] >= smooth_max and b["r_end"] > 3 * a["r_end"]),
              "early roughness growth rate > 0, saturated rms >= 0.1 x depth and > 3x that of g0 = 1"),
        Claim("3", "g0 = 3: the bumps are nearly stationary", "|bump velocity| small",
              {"bump_velocity_cells_per_step": _f(b["bump_velocity"]), "grain_speed": _f(b["grain_speed"])},
              bool(b["rel_rough"] >= smooth_max and abs(b["bump_velocity"]) <= tol),
              f"bumps present (rms >= {smooth_max} x depth) and |velocity| <= {tol} cells/step from the space-time "
              "diagram of the x-averaged depth"),
        Claim("3", "g0 = 5: bumps grow faster", "growth(5) > growth(3)",
              {"growth_rate_g0_5": _f(c["growth"], 5), "growth_rate_g0_3": _f(b["growth"], 5)},
              bool(c["growth"] > b["growth"] > 0 and c["rel_rough"] >= smooth_max),
              "early exponential growth rate of the rms roughness"),
        Claim("3", "g0 = 5: bumps travel upstream", "bump velocity < 0 (-Y)",
              {"bump_velocity_cells_per_step": _f(c["bump_velocity"]), "grain_speed": _f(c["grain_speed"])},
              bool(c["rel_rough"] >= smooth_max and c["bump_velocity"] < -tol),
              f"bumps present (rms >= {smooth_max} x depth) and velocity < -{tol} cells/step (negative = upstream) "
              "from the space-time diagram"),
    ]
    images = {}
    try:
        fig, axs = _figure(3)
        for ax, k in zip(axs, "abc"):
            ax.imshow(r[k]["depth"].T, cmap="viridis", aspect="auto")
            ax.set_title(f"g0 = {r[k]['g0']:g}: depth (x vertical, flow ->)", fontsize=8)
        images["Fig. 3: depth at the end of the runs"] = _save_png(fig, Path(out_dir) / "fig3.png")
        fig, axs = _figure(3)
        for ax, k in zip(axs, "abc"):
            ax.imshow(r[k]["spacetime"], cmap="viridis", aspect="auto")
            ax.set_title(f"g0 = {r[k]['g0']:g}: v = {r[k]['bump_velocity']:+.3f} cells/step", fontsize=8)
            ax.set_xlabel("y (downstream ->)")
            ax.set_ylabel("step")
        images["Fig. 3: space-time diagrams of the x-averaged depth"] = _save_png(fig, Path(out_dir) / "fig3_spacetime.png")
    except Exception:
        pass
    cfg = a["cfg"]
    return CaseResult("3", "Flow at increasing inclination (Fig. 3)", claims, images,
                      notes=(f"g0 enters the Y gradient as g0 * g0_scale with g0_scale = {cfg.rules.g0_scale}, "
                             f"rounding = {cfg.rules.rounding.value}; {cfg.grid.nx}x{cfg.grid.ny} periodic"),
                      elapsed_s=time.perf_counter() - t0)


# ----------------------------------------------------------------------------- Fig. 4

_FAST4 = ["grid.nx=100", "grid.ny=100", "obstacle.length=20", "obstacle.width=15"]


def _front(depth, solid, h0: float, *, rise: float = 0.05, inlet_margin: int = 2, attached_max: float = 2.0) -> dict:
    """Private shock helper for this model (see docs/reproduction.md, "Fig. 4").

    On the column through the obstacle tip (``chuteflow.analysis.centreline_profile``), the
    shock is the upstream edge of the disturbed zone: the first row (from the inlet) whose
    depth exceeds ``(1 + rise) * h0`` with every row from it to the tip disturbed.
    ``standoff = tip_y - front``. Regime: "subsonic" if the disturbed zone reaches within
    ``inlet_margin`` rows of the inlet (the obstacle's influence reaches the inflow: no standing
    shock), "attached" if ``standoff <= attached_max``, else "detached". Also returns the
    jump over the 3 rows downstream of the front and the mean gradient of the deposit.
    """
    from chuteflow.analysis.shocks import centreline_profile

    prof = centreline_profile(depth, solid)
    tip = int(prof.tip_y)
    d = prof.depth[:tip]
    dist = d > (1.0 + rise) * h0
    k = tip
    while k > 0 and dist[k - 1]:
        k -= 1
    standoff = float(tip - k)
    if k >= tip:
        regime, standoff = "attached", 0.0
    elif k < inlet_margin:
        regime = "subsonic"
    elif standoff <= attached_max:
        regime = "attached"
    else:
        regime = "detached"
    jump = float(d[min(k + 3, tip - 1)] - h0) if k < tip else 0.0
    grad = float((d[tip - 1] - d[k]) / max(tip - 1 - k, 1)) if k < tip else 0.0
    return {"regime": regime, "front_y": k, "tip_y": tip, "standoff": standoff, "jump3": jump,
            "deposit_gradient": grad, "apex_depth": float(d[tip - 1])}


def _fig4_run(name: str, phi: float, *, fast: bool, overrides, steps: int | None = None):
    ov = (_FAST4 if fast else []) + [f"rules.phi={phi}"] + list(overrides)
    cfg = load_config(name, overrides=ov)
    n = steps if steps is not None else (2500 if fast else cfg.run.steps)
    m = Model(cfg)
    m.step(n)
    h0 = float(cfg.boundary.inflow_depth) if cfg.boundary.top.value == "inflow_depth" else float(cfg.initial.depth)
    return m, _front(m.state.depth(), m.state.solid, h0)


def _thresholds(phis, regimes):
    """First phi (sweeping up) that is not subsonic, and first that is attached."""
    first_detached = next((p for p, r in zip(phis, regimes) if r != "subsonic"), None)
    first_attached = next((p for p, r in zip(phis, regimes) if r == "attached"), None)
    return first_detached, first_attached


@register_case("4", "Flow past a wedge: detached bow shock at phi 1.09; regimes by a sweep of phi; pyramid")
def run_fig4(out_dir: Path, *, fast: bool = False, overrides=()) -> CaseResult:
    t0 = time.perf_counter()
    phi0 = 1.09
    m, sp = _fig4_run("fig4", phi0, fast=fast, overrides=overrides)
    stall = None
    try:
        from chuteflow.inclination import measure_stall

        stall = measure_stall(m.config)
    except Exception:
        pass
    phis = [1.02, 1.06, 1.08, 1.10, 1.13, 1.16, 1.2, 1.3] if fast else \
        [1.02, 1.04, 1.06, 1.08, 1.09, 1.10, 1.12, 1.13, 1.16, 1.2, 1.3, 1.5]
    sweep = []
    for p in phis:
        if abs(p - phi0) < 1e-12:
            s = sp
        else:
            _, s = _fig4_run("fig4", p, fast=fast, overrides=overrides)
        sweep.append((p, s["regime"], s["standoff"], s["deposit_gradient"]))
    regimes = [s[1] for s in sweep]
    lo, hi = _thresholds(phis, regimes)
    mp, spp = _fig4_run("fig4_pyramid", phi0, fast=fast, overrides=overrides)
    claims = [
        Claim("4", "at phi = 1.09 the shock is detached from the wedge", "detached bow shock",
              {"regime": sp["regime"], "standoff_cells": sp["standoff"], "front_row": sp["front_y"],
               "apex_row": sp["tip_y"], "deposit_gradient": _f(sp["deposit_gradient"], 3),
               "base_slope": _f(m.config.rules.base_slope)},
              sp["regime"] == "detached",
              "centreline upstream of the apex: the edge of the zone deeper than 1.05 x inlet depth stands more "
              "than 2 cells from the apex and more than 2 rows from the inlet"),
        Claim("4", "subsonic below phi ~ 1.08, detached above", "threshold 1.08",
              {"first_non_subsonic_phi": lo, "sweep": [[p, r, _f(so, 1)] for p, r, so, _ in sweep]},
              bool(lo is not None and abs(lo - 1.08) <= 0.025),
              "lowest swept phi whose regime is not subsonic, within 0.025 of 1.08"),
        Claim("4", "attached above phi ~ 1.13", "threshold 1.13",
              {"first_attached_phi": hi, "max_swept_phi": phis[-1]},
              bool(hi is not None and abs(hi - 1.13) <= 0.035),
              "lowest swept phi whose regime is attached, within 0.035 of 1.13"),
        Claim("4", "a pyramid gives shocks (Gray et al.)", "shock in front of the pyramid",
              {"regime": spp["regime"], "standoff_cells": spp["standoff"], "jump_3_rows": _f(spp["jump3"], 2)},
              bool(spp["regime"] in ("detached", "attached") and spp["jump3"] >= 0.2 * mp.config.initial.depth),
              "a standing front upstream of the pyramid's corner (not reaching the inlet) across which the depth "
              "rises by >= 20% of the inlet depth within 3 rows"),
    ]
    images = {}
    try:
        fig, axs = _figure(3)
        for ax, (mm, title) in zip(axs[:2], ((m, f"wedge, phi {phi0}"), (mp, f"pyramid, phi {phi0}"))):
            d = mm.state.depth()
            im = ax.imshow(np.where(mm.state.solid, np.nan, d), cmap="RdBu_r", vmin=0, vmax=2 * mm.config.initial.depth)
            ax.set_title(title + f" ({mm.state.step} steps)", fontsize=8)
            fig.colorbar(im, ax=ax)
        code = {"subsonic": 0, "detached": 1, "attached": 2}
        axs[2].plot(phis, [code[r] for r in regimes], "o-")
        axs[2].set_yticks([0, 1, 2], ["subsonic", "detached", "attached"])
        axs[2].axvline(1.08, color="g", ls="--")
        axs[2].axvline(1.13, color="r", ls="--")
        axs[2].set_xlabel("phi")
        images["Fig. 4: depth past a wedge and a pyramid, and the regime sweep"] = _save_png(fig, Path(out_dir) / "fig4.png")
    except Exception:
        pass
    notes = f"{m.config.grid.nx}x{m.config.grid.ny}, {m.state.step} steps per run"
    if stall is not None:
        notes += (f"; stall inclination (stopping) {stall['stopping']:.4f} h.u./cell, starting "
                  f"{stall['starting']:.4f}, noiseless estimate nu/beta = {stall['reference']:.4f}")
    return CaseResult("4", "Flow past an obstacle (Fig. 4)", claims, images, notes=notes,
                      elapsed_s=time.perf_counter() - t0)
