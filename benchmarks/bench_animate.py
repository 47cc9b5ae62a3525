"""Frames per second of ``chuteflow animate``: the blitting renderer against a full redraw of
the same figure per frame (the renderer before it), measured in the same run.

    python benchmarks/bench_animate.py [--frames 200] [--size 48] [--out bench-animate.json]

The run is the paper's chute (the ``fig6`` preset) on size x size cells with a snapshot every
step; both renderers draw the same frames of it to MP4. The target: a 200-frame movie in under
a minute on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path


def _run(size: int, frames: int, folder: Path) -> Path:
    import chuteflow

    cfg = chuteflow.load_scenario("fig6", overrides={"grid.nx": size, "grid.ny": size,
                                                     "run.steps": frames - 1, "run.output_steps": []})
    out = folder / "run.nc"
    with chuteflow.Simulation(cfg) as sim:
        sim.add_writer("out", chuteflow.DatasetWriter(out, overwrite=True), chuteflow.IterationInterval(1))
        sim.run()
    return out


def full_redraw(run: Path, path: Path) -> int:
    """The baseline: one matplotlib figure redrawn in full and grabbed for every frame."""
    import numpy as np
    from matplotlib.animation import FFMpegWriter
    from matplotlib.figure import Figure
    from matplotlib import rc_context

    from chuteflow.io import open_run
    from chuteflow.plotting.animation import ffmpeg_exe

    ds = open_run(run).data
    z = np.asarray(ds["depth"].values)
    fig = Figure(figsize=(6.4, 5.6), dpi=100, layout="constrained")
    ax = fig.add_subplot()
    im = ax.imshow(z[0], cmap="cividis", vmin=float(z.min()), vmax=float(z.max()))
    fig.colorbar(im, ax=ax, label="depth (h.u.)")
    title = ax.set_title("step 0")
    with rc_context({"animation.ffmpeg_path": ffmpeg_exe()}):
        writer = FFMpegWriter(fps=10, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
        with writer.saving(fig, str(path), dpi=100):
            for i in range(z.shape[0]):
                im.set_data(z[i])
                title.set_text(f"step {i}")
                writer.grab_frame()
    return z.shape[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--size", type=int, default=48)
    ap.add_argument("--out", type=Path, default=Path("bench-animate.json"))
    a = ap.parse_args(argv)
    from chuteflow.plotting import animate

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run = _run(a.size, a.frames, tmp)
        t0 = time.perf_counter()
        n = full_redraw(run, tmp / "base.mp4")
        t_base = time.perf_counter() - t0
        t0 = time.perf_counter()
        animate(run, tmp / "new.mp4", kind="depth")
        t_new = time.perf_counter() - t0
    res = {"frames": n, "size": f"{a.size} x {a.size}", "baseline_s": round(t_base, 2), "animate_s": round(t_new, 2),
           "baseline_fps": round(n / t_base, 1), "animate_fps": round(n / t_new, 1),
           "speedup": round(t_base / t_new, 2), "target": "200 frames < 60 s", "met": bool(t_new * 200 / n < 60),
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cpus": os.cpu_count()}
    print(json.dumps(res, indent=1))
    a.out.write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
