"""Fast (CI-sized) reproductions of the paper's Figs. 5-8 (chuteflow.reproduction.fig5_8).

Claims that chuteflow reproduces are asserted to hold; claims it does not reproduce (see
docs/reproduction.md) are run and checked for a well-formed, computed verdict and marked xfail,
so that a change that makes them hold shows up as XPASS.
"""

from __future__ import annotations

import math

import pytest

from chuteflow.reproduction.base import Claim, cases


def _run(fig, tmp_path, overrides=()):
    res = cases()[fig].run(tmp_path, fast=True, overrides=list(overrides))
    assert res.figure == fig
    assert res.claims and all(isinstance(c, Claim) for c in res.claims)
    assert all(isinstance(c.holds, bool) for c in res.claims)
    for p in res.images.values():
        assert p.exists() and p.stat().st_size > 0
    return res


def _by_start(res, text):
    hits = [c for c in res.claims if c.claim.startswith(text)]
    assert len(hits) == 1, [c.claim for c in res.claims]
    return hits[0]


@pytest.fixture(scope="module")
def fig5(tmp_path_factory):
    return _run("5", tmp_path_factory.mktemp("fig5"))


def test_fig5_stripes(fig5):
    s = _by_start(fig5, "streamwise stripes")
    r = _by_start(fig5, "the stripes are regularly spaced")
    assert s.holds, s.measured
    assert r.holds, r.measured
    assert 4.0 <= r.measured["wavelength"] <= 141 / 3


def test_fig5_velocity_profiles(fig5):
    v = _by_start(fig5, "streamwise velocity lower on crests")
    assert v.holds and v.measured["v_y_crests"] < v.measured["v_y_troughs"], v.measured
    t = _by_start(fig5, "spanwise flow runs toward the crests")
    assert t.holds, t.measured


# under the default sequential update 0.225, 0.219, 0.232, 0.213 at seeds 0-3 (criterion 0.25);
# under the synchronous one it was marginal: 0.281, 0.135, 0.252, 0.156 (docs/reproduction.md)
def test_fig5_spanwise_velocity_near_zero_at_the_extrema(fig5):
    z = _by_start(fig5, "spanwise velocity near zero")
    assert math.isfinite(z.measured["mean_abs_vx_at_extrema_over_max"])
    assert z.holds, z.measured


def test_fig5_rough_bottom_off_breaks_the_claims(tmp_path):
    res = _run("5", tmp_path, ["rules.rough_bottom=false"])
    assert "rough bottom False" in res.notes
    for c in res.claims:
        assert not c.holds, (c.claim, c.measured)


def test_fig6_chevrons(tmp_path):
    res = _run("6", tmp_path)
    late = _by_start(res, "upstream-pointing (Lambda) chevrons near both walls at a later")
    assert late.holds, late.measured
    for side in ("left", "right"):
        assert late.measured[side]["lam"] and late.measured[side]["angle"] > 0



# holds under the default sequential update; under the synchronous one no line is detected at
# 450-550 steps since the free-outflow fix (test_fig6_synchronous_update_has_no_chevrons_at_500_steps)
def test_fig6_chevrons_at_the_captions_500_steps(tmp_path):
    res = _run("6", tmp_path)
    early = _by_start(res, "upstream-pointing (Lambda) chevrons near both walls at the caption's")
    assert set(early.measured["lambda_lines"]) == {"left", "right"}
    assert early.holds, early.measured


def test_fig6_chevrons_at_500_steps_with_the_old_outlet(tmp_path):
    # under the preset's no-slip reading (no_memory) and the old free-outflow ghost ('continue')
    res = _run("6", tmp_path, ["boundary.free_outflow_rule=continue"])
    early = _by_start(res, "upstream-pointing (Lambda) chevrons near both walls at the caption's")
    assert early.holds, early.measured


def test_fig6_synchronous_update_has_no_chevrons_at_500_steps(tmp_path):
    # the default no-slip reading (v_y = 0 at the wall points) under the synchronous update: no
    # line yet at 500 steps (the sequential default has them: test_fig6_chevrons_at_the_captions_500_steps)
    res = _run("6", tmp_path, ["boundary.no_slip_rule=zero", "rules.update=synchronous"])
    early = _by_start(res, "upstream-pointing (Lambda) chevrons near both walls at the caption's")
    assert early.holds is False
    assert early.measured["lambda_lines"] == {"left": 0, "right": 0}


@pytest.mark.xfail(reason="Fig. 7 not reproduced: the near-wall ridge is wall-parallel and does not move away (docs/reproduction.md)", strict=False)
def test_fig7_chevron_evolution(tmp_path):
    res = _run("7", tmp_path)
    meas = res.claims[0].measured
    assert meas["steps"] == [7500, 12300, 17300]
    assert all(isinstance(a, float) for a in meas["angle_deg"])
    assert all(c.holds for c in res.claims), [(c.claim, c.measured) for c in res.claims]


@pytest.mark.xfail(reason="Fig. 8 not reproduced: no lattice of scales (docs/reproduction.md)", strict=False)
def test_fig8_lattice(tmp_path):
    res = _run("8", tmp_path)
    c = res.claims[0]
    assert all(math.isfinite(c.measured[k]) for k in ("cross_wavelength", "stream_wavelength"))
    assert c.holds, c.measured
