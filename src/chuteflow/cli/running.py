"""Running a configuration to an output file, shared by ``run`` and ``resume``."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import typer

from chuteflow.io import CheckpointWriter, DatasetWriter
from chuteflow.io.dataset import check_output_path
from chuteflow.io.safety import WriteLock
from chuteflow.simulation import AnyOf, IterationInterval, Simulation, SpecifiedSteps


def checkpoint_path(out: Path) -> Path:
    return out.with_name(out.name + ".ckpt.npz")


class Progress:
    """A rich progress bar with steps/s and cell-updates/s; silent when not on a terminal."""

    def __init__(self, total: int, cells: int, *, enabled: bool):
        self.total, self.cells, self.enabled = total, cells, enabled and sys.stderr.isatty()
        self._bar = None

    def __enter__(self):
        if self.enabled:
            from rich.progress import BarColumn, Progress as RichProgress, TextColumn, TimeRemainingColumn

            self._bar = RichProgress(TextColumn("[bold]step {task.completed}/{task.total}"), BarColumn(),
                                     TextColumn("{task.fields[rate]}"), TimeRemainingColumn(), transient=True)
            self._bar.__enter__()
            self._task = self._bar.add_task("run", total=self.total, rate="")
            self._t0, self._done = time.perf_counter(), 0
        return self

    def update(self, sim, start: int) -> None:
        if self._bar is None:
            return
        done = sim.clock.step - start
        dt = max(time.perf_counter() - self._t0, 1e-9)
        rate = f"{done / dt:,.0f} steps/s  {done * self.cells / dt / 1e6:,.1f} M cell-updates/s"
        self._bar.update(self._task, completed=done, rate=rate)

    def __exit__(self, *exc):
        if self._bar is not None:
            self._bar.__exit__(*exc)


def add_standard_outputs(sim: Simulation, out: Path, *, start: int, stop: int, overwrite=False, append=False):
    rc = sim.config.run
    # a continuation (append) writes exactly the snapshots an uninterrupted run would have
    # written after ``start``; a fresh output starts with the snapshot at ``start``
    first = [] if append else [start]
    schedules = [SpecifiedSteps([*first, stop, *rc.output_steps])]
    if rc.output_every > 0:
        schedules.append(IterationInterval(rc.output_every))
    writer = DatasetWriter(out, format=rc.format.value if out.suffix.lower() not in (".nc", ".zarr") else None,
                           velocity=rc.velocity, flux=rc.flux, overwrite=overwrite, append=append)
    sim.add_writer("output", writer, AnyOf(*schedules))
    if rc.checkpoint_every > 0:
        sim.add_writer("checkpoint", CheckpointWriter(checkpoint_path(out)), IterationInterval(rc.checkpoint_every))
    return writer


def run_to_output(cfg, out: Path, *, overwrite: bool = False, quiet: bool = False, state=None,
                  append: bool = False, until: int | None = None) -> Simulation:
    out = Path(out)
    # a second writer of this output (or of its checkpoint) is refused here, before anything
    with WriteLock(out, checkpoint_path(out)):
        return _run_locked(cfg, out, overwrite=overwrite, quiet=quiet, state=state, append=append, until=until)


def _run_locked(cfg, out: Path, *, overwrite, quiet, state, append, until) -> Simulation:
    if not append:
        check_output_path(out, overwrite=overwrite)
    check_output_path(checkpoint_path(out), overwrite=True)
    sim = Simulation(cfg, state=state)  # builds and validates the state before any file is made
    start = sim.clock.step
    stop = until if until is not None else start + cfg.run.steps
    add_standard_outputs(sim, out, start=start, stop=stop, overwrite=overwrite, append=append)
    ny, nx = sim.state.shape
    t0 = time.perf_counter()
    with Progress(stop - start, ny * nx, enabled=not quiet) as bar:
        if bar.enabled:  # no extra stops in the stepping when nobody watches
            chunk = max(1, min(1000, (stop - start) // 100 or 1))
            sim.add_callback("progress", lambda s: bar.update(s, start), IterationInterval(chunk))
        try:
            sim.run(until=stop)
        finally:
            sim.close()
    dt = time.perf_counter() - t0
    b = sim.state.budget()
    if not quiet:
        typer.echo(f"wrote {out}: steps {start}..{stop} of '{cfg.name}' ({ny}x{nx}) in {dt:.2f} s; "
                   f"budget error {b.error} units (volume {b.volume * 2.0**-24:.6g}, in {b.inflow * 2.0**-24:.6g}, "
                   f"out {b.outflow * 2.0**-24:.6g})")
    return sim
