"""Animate a short run of travelling bumps (Fig. 3c) to GIF and MP4 (ffmpeg from imageio-ffmpeg)."""

import chuteflow
from chuteflow import plotting

cfg = chuteflow.load_scenario("fig3c", overrides={"grid.nx": 40, "grid.ny": 40, "run.steps": 200,
                                                   "run.output_every": 10})
with chuteflow.Simulation(cfg) as sim:
    sim.add_writer("out", chuteflow.DatasetWriter("bumps.zarr", overwrite=True), chuteflow.IterationInterval(10))
    sim.run()
plotting.animate("bumps.zarr", "bumps.gif", kind="relief", fps=8, detrend=True)
plotting.animate("bumps.zarr", "bumps.mp4", kind="depth", fps=8)
fig = plotting.snapshot_figure("bumps.zarr", "spacetime")
plotting.save_figure(fig, "bumps-spacetime.png")
