"""Fig. 2 in miniature: random Fourier modes relax until no slope exceeds the angle of repose.

Runs the `fig2` scenario (with an override), writes NetCDF, reads it back and draws the shaded
relief, the 3D surface and the slope histogram.
"""

import chuteflow
from chuteflow import plotting

cfg = chuteflow.load_scenario("fig2", overrides={"run.steps": 200, "run.output_every": 50})
with chuteflow.Simulation(cfg) as sim:
    sim.add_writer("out", chuteflow.DatasetWriter("fig2.nc", overwrite=True), chuteflow.IterationInterval(50))
    sim.run()
print(sim)

run = chuteflow.open_run("fig2.nc")
print(run)
last = run.data.isel(time=-1)
plotting.save_figure(plotting.relief(last.height), "fig2-relief.png")
plotting.save_figure(plotting.surface3d(last.height), "fig2-surface.png")
plotting.save_figure(plotting.slope_histogram(last.height, beta=cfg.rules.beta), "fig2-slopes.pdf")
