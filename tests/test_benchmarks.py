"""The benchmark scripts' bookkeeping: target verdicts and the Markdown table of a run (the
timings themselves are not tested: they belong to ``benchmarks/``, run by hand)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCH))

import bench_step  # noqa: E402
import table  # noqa: E402


def _row(size, threads, rate, **extra):
    return {"size": size, "rules": "visc_noise", "impl": "compiled", "threads": threads, "rate": rate,
            "x_numpy": rate / 8e6, "roofline_fraction": rate * 57 / 50e9, "held_bytes_per_cell": 33.2, **extra}


def test_target_verdicts_say_met_or_by_how_much(capsys):
    rows = [_row("1024x1024", 1, 200e6), _row("1024x1024", 2, 380e6),
            _row("4096x4096", 1, 200e6), _row("4096x4096", 2, 360e6)]
    out = {t["target"]: t for t in bench_step.check_targets(rows, {})}
    rate = out["1024^2 visc+noise, 2 threads, Mcu/s"]
    assert rate["value"] == pytest.approx(380.0) and not rate["met"]
    assert out["1024^2 visc+noise, 2 threads / 1 thread"]["value"] == pytest.approx(1.9)
    assert out["1024^2 visc+noise, 2 threads / 1 thread"]["met"]
    assert out["4096^2 visc+noise, 2 threads, fraction of roofline"]["value"] == pytest.approx(360e6 * 57 / 50e9)
    printed = capsys.readouterr().out
    assert "MISSED by 5%" in printed and "MET" in printed


def test_table_renders_a_run_and_marks_the_re_measured_rows(tmp_path, capsys):
    run = {
        "info": {"command": "bench_step.py --reps 5", "date": "2026-12-14 00:19:34", "cpus": 2, "numba": "0.68.1",
                 "loadavg_start": [0.7, 0.7, 0.9], "loadavg_end": [1.4, 1.2, 1.1]},
        "bytes_per_cell_update": 57,
        "bandwidth_GBps": {"2": {"copy": 37.5, "triad": 26.1, "update": 44.2, "roofline_bw": 51.9,
                                 "roofline_bw_samples": [44.2, 51.9]}},
        "rows": [{"size": "1024x1024", "rules": "visc_noise", "impl": "numpy", "threads": 1, "rate": 8e6},
                 _row("1024x1024", 2, 410e6, rate_samples=[410e6, 398e6])],
        "targets": [{"target": "1024^2 visc+noise, 2 threads, Mcu/s", "value": 410.3, "goal": 400.0, "met": True}],
    }
    path = tmp_path / "results.json"
    path.write_text(json.dumps(run))
    assert table.main([str(path)]) == 0
    md = capsys.readouterr().out
    assert "| 1024x1024 | visc_noise | compiled | 2 | 410.00 * |" in md
    assert "- 1024x1024 2 thread(s): 410, 398" in md
    assert "best of 2 measurements spread over the run: 44.2, 51.9 GB/s" in md
    assert "- target 1024^2 visc+noise, 2 threads, Mcu/s: 410 (goal 400): met" in md


def test_the_committed_results_render():
    """``benchmarks/results.json`` is the run the docs quote; it must stay readable by table.py."""
    assert table.main([str(BENCH / "results.json")]) == 0
