"""Checkpoints: the whole state, bit for bit, with the configuration that produced it.

Written atomically: to a temporary file in the same directory, fsynced, then renamed over the
target; the previous checkpoint is kept as ``<name>.prev``. A reader therefore always finds a
complete checkpoint, even if the writer was killed (SIGKILL) in the middle of a write.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from chuteflow.config import Config, config_from_dict
from chuteflow.errors import OutputError, StateError
from chuteflow.kernels.fixedpoint import FRAC_BITS
from chuteflow.state import State

if TYPE_CHECKING:  # the simulation imports its writers' module, not the other way at run time
    from chuteflow.simulation import Simulation

_FIELDS = ("height", "base", "solid", "vx", "vy", "inflow_memory")


def save_checkpoint(state: State, config: Config, path: str | Path) -> Path:
    p = Path(path)
    if p.suffix != ".npz":
        p = p.with_suffix(p.suffix + ".npz") if p.suffix else p.with_suffix(".npz")
    meta = {
        "step": state.step, "inflow": str(state.inflow), "outflow": str(state.outflow),
        "initial_volume": str(state.initial_volume), "fixed_point_bits": FRAC_BITS,
        "config": config.to_dict(),
    }
    try:
        fd, tmp = tempfile.mkstemp(prefix=p.name + ".", suffix=".tmp", dir=p.parent)
    except OSError as exc:
        raise OutputError(f"checkpoint '{p}' cannot be written: {exc.strerror}") from None
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, meta=np.array(json.dumps(meta)), **{k: getattr(state, k) for k in _FIELDS})
            f.flush()
            os.fsync(f.fileno())
        if p.exists():
            os.replace(p, p.with_name(p.name + ".prev"))
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return p


def load_checkpoint(path: str | Path) -> tuple[Config, State]:
    p = Path(path)
    if not p.exists():
        raise StateError(f"checkpoint '{p}' does not exist")
    try:
        with np.load(p, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            arrays = {k: z[k] for k in _FIELDS}
    except (OSError, ValueError, KeyError) as exc:
        raise StateError(f"checkpoint '{p}' is not a readable chuteflow checkpoint ({exc.__class__.__name__})") from None
    if meta.get("fixed_point_bits") != FRAC_BITS:
        raise StateError(f"checkpoint '{p}' uses {meta.get('fixed_point_bits')} fixed-point bits, this chuteflow uses {FRAC_BITS}")
    config = config_from_dict(meta["config"])
    state = State(height=arrays["height"], base=arrays["base"], solid=arrays["solid"].astype(bool),
                  vx=arrays["vx"], vy=arrays["vy"], inflow_memory=arrays["inflow_memory"],
                  step=int(meta["step"]), inflow=int(meta["inflow"]), outflow=int(meta["outflow"]),
                  initial_volume=int(meta["initial_volume"]))
    return config, state


class CheckpointWriter:
    """A writer for :class:`~chuteflow.simulation.Simulation` that saves a checkpoint."""

    needs_diagnostics = False

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def open(self, sim: Simulation) -> None:
        # temporary files of a writer that was killed before its rename are garbage
        if self.path.parent.is_dir():
            for stale in self.path.parent.glob(self.path.name + ".*.tmp"):
                try:
                    stale.unlink()
                except OSError:
                    pass

    def write(self, sim: Simulation, diagnostics: dict[str, Any] | None) -> None:
        save_checkpoint(sim.state, sim.config, self.path)

    def close(self, sim: Simulation) -> None:
        pass
