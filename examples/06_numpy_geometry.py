"""Geometry made in Python: a NumPy obstacle mask, base and initial depth given directly.

A chute 60 cells wide and 90 long, its base tilted and bumpy, a circular boulder in the middle
and a heap of material at the top; every array is (ny, nx), row 0 the inlet.
"""

import numpy as np

import chuteflow

cfg = chuteflow.load_scenario("chute", overrides={"grid.nx": 60, "grid.ny": 90, "run.steps": 400})
ny, nx = cfg.grid.ny, cfg.grid.nx
y, x = np.mgrid[0:ny, 0:nx]

solid = (x - nx / 2) ** 2 + (y - ny / 2) ** 2 < 8 ** 2          # True = solid (the boulder)
base = -0.2 * y + 0.5 * np.sin(2 * np.pi * x / 15)                # tilted (0.2 h.u. per cell), bumpy
depth = np.where(y < 20, 12.0, 2.0)                               # a heap at the top, a thin layer below

sim = chuteflow.Simulation(cfg, depth=depth, base=base, solid=solid)
sim.add_writer("out", chuteflow.DatasetWriter("boulder.nc", overwrite=True), chuteflow.IterationInterval(100))
sim.run()
sim.close()

run = chuteflow.open_run("boulder.nc")
print(run.data["depth"].isel(time=-1).where(~run.data["solid"]).mean().item(),
      int(run.budget["budget_error"].values[-1]))
