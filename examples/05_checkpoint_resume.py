"""Checkpoint and resume from Python through the command line (the same as in a terminal):
a run cut short is continued to the identical result."""

import numpy as np

import chuteflow
from chuteflow.cli.main import main

common = ["chute", "--set", "grid.nx=24", "--set", "grid.ny=32", "--set", "rules.base_slope=16",
          "--set", "run.output_every=20", "--checkpoint-every", "40", "-q", "--overwrite"]
main(["run", *common, "--steps", "200", "--out", "full.nc"])
main(["run", *common, "--steps", "120", "--out", "part.nc"])      # stops early (as if killed)
main(["resume", "part.nc.ckpt.npz", "--until", "200", "-q"])       # continues part.nc to step 200

a, b = chuteflow.open_run("full.nc").data, chuteflow.open_run("part.nc").data
same = all(np.array_equal(a[v].values, b[v].values) for v in a.data_vars)
print("resumed run identical to the uninterrupted one:", same)
assert same
