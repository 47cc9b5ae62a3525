"""The reading matrix machinery (issue 11), on tiny grids: the full matrix runs outside CI
(`chuteflow reproduce --readings`, docs/reproduction.md)."""

import json

import pytest

from chuteflow.cli.main import main
from chuteflow.reproduction.readings import OPTIONS, available, matrix_markdown, reading_matrix


def test_options_present_or_reported_missing():
    have, missing = available()
    assert set(have) | set(missing) == set(OPTIONS)
    assert "rules.phi_reference" in have


@pytest.fixture(scope="module")
def fast_matrix():
    return reading_matrix(fast=True, figures=["2", "8"])


def test_fast_matrix_cells(fast_matrix):
    rows = fast_matrix["rows"]
    assert {r["figure"] for r in rows} == {"2", "8"}
    for r in rows:
        assert r["claims"] and all(isinstance(v, bool) for v in r["claims"].values())
        assert r["measured"]
    md = matrix_markdown(fast_matrix)
    assert "## Fig. 2" in md and "## Fig. 8" in md and "| defaults |" in md


def test_fig2_text_claim_decided_by_the_stop_rule(fast_matrix):
    if "rules.stop_rule" not in fast_matrix["options"]:
        pytest.skip("rules.stop_rule is not in this build")
    fig2 = {r["reading"]["rules.stop_rule"]: r for r in fast_matrix["rows"]
            if r["figure"] == "2" and "rules.stop_rule" in r["reading"]}
    text = "total slope below 1/beta (text)"
    assert fig2["axis"]["claims"][text] is False       # measured ~1.96/beta
    assert fig2["total"]["claims"][text] is True       # measured ~1.0/beta
    assert fig2["axis"]["measured"]["total_cutoff_over_inv_beta"] > 1.5


def test_cli_writes_the_matrix(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["reproduce", "2", "--readings", "--fast", "--out", str(out)]) == 0
    data = json.loads((out / "readings.json").read_text())
    assert data["fast"] is True and data["rows"]
    assert (out / "readings.md").read_text().startswith("# Reading matrix")
    assert main(["reproduce", "5", "--readings", "--fast", "--out", str(tmp_path / "x")]) == 2
