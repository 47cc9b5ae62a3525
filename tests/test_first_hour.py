"""A new user's first hour (issue 13), driven through the CLI and the public API: progress of
every long verb, measures that say "not applicable" where they do not apply, everyday tasks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from chuteflow.cli.main import main

SMALL = ["--set", "grid.nx=40", "--set", "grid.ny=40"]


def _cli(capsys, *args):
    rc = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return rc, out, err


# ----------------------------------------------------------------------------- progress

def test_run_reports_progress_lines_off_a_terminal_and_nothing_with_quiet(capsys, tmp_path):
    rc, out, err = _cli(capsys, "run", "fig2", "--out", tmp_path / "a.nc", "--steps", 200, *SMALL)
    assert rc == 0
    lines = [ln for ln in err.splitlines() if ln.startswith("run 'fig2': step ")]
    assert [ln.split()[3] for ln in lines] == ["50/200", "100/200", "150/200", "200/200"]
    assert "steps/s" in lines[-1]
    assert "(40 x 40)" in out  # sizes are nx x ny
    rc, out, err = _cli(capsys, "-q", "run", "fig2", "--out", tmp_path / "b.nc", "--steps", 200, *SMALL)
    assert rc == 0 and out == "" and err == ""


def test_reproduce_reports_each_run_and_each_figure(capsys, tmp_path):
    rc, out, err = _cli(capsys, "reproduce", "2", "--fast", "--out", tmp_path / "rep")
    assert rc == 0
    assert "Fig. 2: run 1: fig2 in " in err
    assert "reproduce: figure 1/1: Fig. 2 done in" in err and "claims hold" in err


def test_sweep_reports_one_line_per_point(capsys, tmp_path):
    rc, out, err = _cli(capsys, "sweep", "fig2", "--vary", "rules.delta=0,0.02", "--steps", 50, *SMALL,
                        "--serial", "--out", tmp_path / "s.zarr", "-m", "mean_depth")
    assert rc == 0
    points = [ln for ln in err.splitlines() if ": point " in ln]
    assert len(points) == 2 and "rules.delta=0.02 done" in points[-1]


def test_kernel_first_call_is_announced_with_its_duration(capsys):
    import numba

    from chuteflow import progress
    from chuteflow.kernels import compiled, first_call_hooks

    @numba.njit(cache=False)
    def fresh(x):
        return x + 1

    events = []
    first_call_hooks[:] = [lambda *a, **k: events.append(a[0])]
    try:
        assert compiled._first_call(fresh, 1) == 2
        assert compiled._first_call(fresh, 2) == 3  # compiled now: no second notice
    finally:
        first_call_hooks[:] = []
    assert events == ["start", "end"]
    progress.set_enabled(None)
    progress._kernel_notice("end", "run_serial", 12.3, True)
    assert "kernel run_serial compiled in 12.3 s" in capsys.readouterr().err


def test_progress_nests_and_is_silent_when_disabled(capsys):
    from chuteflow.progress import Progress, set_enabled

    set_enabled(None)
    with Progress("outer", 2, unit="figure") as outer:
        with Progress("inner", None, unit="run") as inner:
            inner.advance(item="a")
        outer.advance(item="one")
    err = capsys.readouterr().err
    assert "  inner: run 1: a" in err and "outer: figure 1/2: one" in err
    set_enabled(False)
    try:
        with Progress("x", 1) as p:
            p.advance(item="y")
        assert capsys.readouterr().err == ""
    finally:
        set_enabled(None)


# ----------------------------------------------------------------------------- not applicable

def _ds(depth, *, solid=None, times=None, config=None, **extra):
    import xarray as xr

    depth = np.asarray(depth, float)
    nt, ny, nx = depth.shape
    solid = np.zeros((ny, nx), bool) if solid is None else solid
    data = {"depth": (("time", "y", "x"), depth), "height": (("time", "y", "x"), depth),
            "solid": (("y", "x"), solid)}
    data.update({k: (("time", "y", "x"), v) for k, v in extra.items()})
    t = np.arange(nt) * 10 if times is None else np.asarray(times)
    attrs = {"config_json": json.dumps(config)} if config is not None else {}
    return xr.Dataset(data, coords={"time": t, "y": np.arange(ny), "x": np.arange(nx)}, attrs=attrs)


def test_each_measure_says_not_applicable_where_the_answer_is_no():
    from chuteflow.analysis import analyze_dataset

    rng = np.random.default_rng(0)
    ny, nx = 60, 40
    moving = 10 + rng.random((3, ny, nx))                      # the surface changes every record
    yy, xx = np.mgrid[:ny, :nx]
    disc = (yy - 30) ** 2 + (xx - 20) ** 2 < 25                # a circular obstacle
    chute = {"boundary": {"top": "inflow_depth", "bottom": "free_outflow", "left": "no_flux",
                          "right": "no_flux"}}
    out = analyze_dataset(_ds(moving, solid=disc, times=[0, 7500, 12300], config=chute))
    na = {k for k, v in out.items() if isinstance(v, dict) and "not_applicable" in v}
    # obstacle: no repose angle, no stripes, no lattice; no-flux walls: no chevrons; uneven
    # records on an open chute: no bump velocity
    assert {"slopes", "stripes", "lattice", "chevrons", "bumps"} <= na
    assert "not evenly spaced" in analyze_dataset(_ds(moving, times=[0, 7500, 12300]), what=["bumps"])["bumps"]["not_applicable"]
    # a still, featureless layer: no stripes, no lattice, no chevrons at friction walls
    flat = np.full((2, ny, nx), 5.0)
    walls = {"boundary": {"left": "no_slip", "right": "no_slip"}, "initial": {"notch_width": 2}}
    out = analyze_dataset(_ds(flat, config=walls), what=["stripes", "lattice", "chevrons", "slopes"])
    assert "not_applicable" in out["stripes"] and "not_applicable" in out["chevrons"]
    assert out["lattice"].get("is_lattice") is False or "not_applicable" in out["lattice"]
    assert "cutoff" in out["slopes"]  # at rest, no obstacle: the measure applies
    noise = rng.standard_normal((1, 64, 64))
    assert analyze_dataset(_ds(noise), what=["lattice"])["lattice"]["is_lattice"] is False


def test_analyze_does_not_crash_on_uneven_snapshots_and_says_why(capsys, tmp_path):
    out = tmp_path / "u.nc"
    rc, _, _ = _cli(capsys, "-q", "run", "fig6", "--out", out, "--steps", 200, "--set", "grid.nx=40",
                    "--set", "grid.ny=60", "--set", "run.output_steps=[30,70,200]")
    assert rc == 0
    rc, text, err = _cli(capsys, "analyze", out)
    assert rc == 0, err
    assert "bumps: not applicable: " in text and "shock: not applicable: the domain has no obstacle" in text
    assert "flow:" in text and "mean_speed" in text


def test_chevrons_of_analyze_are_the_reproductions(tmp_path):
    """One implementation: the dominant ridge line of the Fig. 6/7 reproduction and of
    ``analyze --what chevrons`` on the same field are the same line."""
    from chuteflow import DatasetWriter, Simulation, load_config
    from chuteflow.analysis import analyze_dataset
    from chuteflow.io import open_run
    from chuteflow.reproduction.fig5_8 import _chevrons, _dominant
    from chuteflow.simulation import SpecifiedSteps

    cfg = load_config("fig6", overrides=["grid.nx=100", "run.steps=500"])
    sim = Simulation(cfg)
    sim.add_writer("o", DatasetWriter(tmp_path / "c.nc"), SpecifiedSteps([500]))
    sim.run()
    sim.close()
    ref = _dominant(_chevrons(sim.state.depth(), sim.config))
    got = analyze_dataset(open_run(tmp_path / "c.nc").data.load(), what=["chevrons"])["chevrons"]
    assert ref is not None
    assert got["angle_deg"] == pytest.approx(ref["angle"]) and got["distance_from_wall"] == pytest.approx(ref["distance"])


def test_mean_flow_is_one_measure_in_analyze_and_in_sweeps(tmp_path):
    from chuteflow import DatasetWriter, Simulation, load_config
    from chuteflow.analysis import analyze_dataset
    from chuteflow.io import open_run
    from chuteflow.simulation import SpecifiedSteps
    from chuteflow.sweeps import sweep

    over = ["grid.nx=30", "grid.ny=40", "run.steps=120"]
    ds = sweep("fig6", vary={"rules.delta": [0.0]}, overrides=over, measures=["flow_flux", "flow_speed"],
               executor="serial", progress=False)
    seed = int(ds["run_seed"].values.ravel()[0])
    cfg = load_config("fig6", overrides=over + ["rules.delta=0.0", f"run.seed={seed}"])
    sim = Simulation(cfg)
    sim.add_writer("o", DatasetWriter(tmp_path / "f.nc", flux=True), SpecifiedSteps([0, 60, 120]))
    sim.run()
    sim.close()
    flow = analyze_dataset(open_run(tmp_path / "f.nc").data.load(), what=["flow"])["flow"]
    assert flow["flux"][0] is None and flow["flux"][-1] > 0 and flow["source"] == "flux fields"
    assert float(ds["flow_flux"].values.ravel()[0]) == pytest.approx(flow["flux"][-1])
    assert float(ds["flow_speed"].values.ravel()[0]) == pytest.approx(flow["speed"][-1])
