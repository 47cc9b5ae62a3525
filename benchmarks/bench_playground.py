"""Benchmark of the playground's live view: frames per second that reach a WebSocket client.

    python benchmarks/bench_playground.py                  # fig4 chute at 256x256, 10 s
    python benchmarks/bench_playground.py --size 512 --seconds 5 --steps-per-frame 1

Starts ``chuteflow serve`` in its own process (port 0), connects a WebSocket client (the
``websockets`` library, as a browser's socket would), presses run and counts the frames (each a
full RGBA image of the grid, with its status message) that arrive in ``--seconds`` after a
warm-up. In the same run it times the two pieces of one frame alone, the step
(``steps_per_frame`` steps, with the diagnostics the plot needs) and the rendering, which give
the baseline: the frame rate the server could reach with no network, no event loop and no
pacing. Target: >= 20 frames/s at 256x256 (the server paces itself at 30). Prints a table and
writes ``./bench-playground.json`` (``--json`` elsewhere; ``--overwrite`` to replace it); the
published numbers are ``playground_results.json`` beside this file, copied there by hand.

Run by hand, never in CI: on a shared machine the absolute numbers move with the load; the
ratio delivered / min(baseline, pacing) is what the server's own overhead (event loop, socket,
status messages) costs.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from chuteflow.config import load_config
from chuteflow.playground import Limits, Session
from chuteflow.playground.app import TARGET_FPS

TARGET = 20.0


def _best(fn, reps: int) -> float:
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def baseline(cfg, steps_per_frame: int, reps: int, threads: int) -> dict:
    s = Session(cfg, limits=Limits(max_grid=max(cfg.grid.nx, cfg.grid.ny), threads=threads))
    s.advance(20)  # compiled, buffers warm
    step = _best(lambda: s.advance(steps_per_frame), reps)
    frame = _best(s.frame, reps)
    return {"step_ms": step * 1e3, "render_ms": frame * 1e3, "fps": 1.0 / (step + frame)}


async def _client(url: str, seconds: float, warmup: float, steps_per_frame: int) -> dict:
    import websockets

    async with websockets.connect(url, max_size=None) as ws:
        await ws.send(json.dumps({"op": "speed", "steps_per_frame": steps_per_frame}))
        await ws.send(json.dumps({"op": "run"}))
        t_end_warm = time.perf_counter() + warmup
        while time.perf_counter() < t_end_warm:
            await ws.recv()
        frames, first, last = 0, None, None
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            m = await ws.recv()
            if isinstance(m, bytes):
                frames += 1
            else:
                d = json.loads(m)
                if d["type"] == "status":
                    first = first or d
                    last = d
        dt = time.perf_counter() - t0
        return {"frames": frames, "seconds": dt, "fps": frames / dt,
                "steps_per_s": (last["step"] - first["step"]) / dt, "budget_error": last["budget"]["error_units"],
                "frame_bytes": int(np.prod(last["shape"])) * 4 + 8}


def delivered(a, seconds: float, warmup: float, steps_per_frame: int, threads: int) -> dict:
    """Frames a client receives from ``chuteflow serve`` running as its own process, as for a
    browser (the client here does not share the server's interpreter)."""
    cmd = [sys.executable, "-m", "chuteflow", "serve", a.scenario, "--port", "0", "--threads", str(threads),
           "--max-grid", str(a.size), "--set", f"grid.nx={a.size}", "--set", f"grid.ny={a.size}"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        url = line.split()[2]  # "chuteflow playground: http://127.0.0.1:PORT/  (...)"
        return asyncio.run(_client(url.replace("http", "ws") + "ws", seconds, warmup, steps_per_frame))
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="fig4")
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--warmup", type=float, default=2.0)
    ap.add_argument("--steps-per-frame", type=int, default=4, help="the page's default is 4")
    ap.add_argument("--reps", type=int, default=40)
    ap.add_argument("--threads", type=int, default=1, help="the server's --threads (default 1)")
    # not the tracked playground_results.json: a run never overwrites the published numbers
    ap.add_argument("--json", type=Path, default=Path("bench-playground.json"),
                    help="where to write the results (default: ./bench-playground.json)")
    ap.add_argument("--overwrite", action="store_true", help="replace an existing --json file")
    a = ap.parse_args(argv)
    from chuteflow.errors import ChuteflowError
    from chuteflow.io.safety import check_target

    try:  # refuse before the run, not after it
        check_target(a.json, overwrite=a.overwrite, what="--json", directory=False)
    except ChuteflowError as exc:
        print(f"bench_playground: error: {exc}", file=sys.stderr)
        return 2
    cfg = load_config(a.scenario, overrides=[f"grid.nx={a.size}", f"grid.ny={a.size}"])
    load_before = os.getloadavg()[0]
    base = baseline(cfg, a.steps_per_frame, a.reps, a.threads)
    got = delivered(a, a.seconds, a.warmup, a.steps_per_frame, a.threads)
    result = {
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "machine": platform.node(),
        "cpus": os.cpu_count(), "load_average_1min": [load_before, os.getloadavg()[0]],
        "scenario": a.scenario, "grid": [a.size, a.size], "steps_per_frame": a.steps_per_frame, "threads": a.threads,
        "pacing_fps": TARGET_FPS, "target_fps": TARGET, "baseline": base, "delivered": got,
        "delivered_over_target": got["fps"] / TARGET,
        "delivered_over_ceiling": got["fps"] / min(base["fps"], TARGET_FPS),
    }
    print(f"{a.scenario} {a.size}x{a.size}, {a.steps_per_frame} steps/frame, {a.threads} thread(s), server paced at "
          f"{TARGET_FPS} frames/s; {os.cpu_count()} CPUs, load average {load_before:.1f} -> {os.getloadavg()[0]:.1f}")
    print(f"  baseline (same run): step {base['step_ms']:.2f} ms + render {base['render_ms']:.2f} ms per frame "
          f"-> {base['fps']:.1f} frames/s")
    print(f"  delivered over WebSocket: {got['fps']:.1f} frames/s ({got['frames']} frames in {got['seconds']:.1f} s, "
          f"{got['frame_bytes'] / 1e3:.0f} kB each), {got['steps_per_s']:.0f} steps/s, budget error {got['budget_error']}")
    print(f"  delivered / target {TARGET:.0f}: {result['delivered_over_target']:.2f}   "
          f"delivered / min(baseline, pacing): {result['delivered_over_ceiling']:.2f}")
    tmp = a.json.with_name(a.json.name + ".tmp")
    tmp.write_text(json.dumps(result, indent=1) + "\n")
    tmp.replace(a.json)
    return 0 if got["fps"] >= TARGET else 1


if __name__ == "__main__":
    raise SystemExit(main())
