"""The model: a configuration, the state it acts on, and the step that advances it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from chuteflow.config import Config, load_config
from chuteflow.errors import ConfigError, StateError
from chuteflow.geometry import initial_depth, obstacle_mask, tilted_base
from chuteflow.kernels import StepParams
from chuteflow.kernels.reference import reference_step
from chuteflow.state import State, check_state

KERNELS = ("compiled", "reference")


def build_state(config: Config) -> State:
    """The state at step 0 described by a configuration (base, obstacles, initial surface)."""
    check_memory(config)
    ny, nx = config.grid.ny, config.grid.nx
    solid = obstacle_mask(config)
    base = tilted_base(ny, nx, config.rules.base_slope)
    if config.initial.kind.value == "file":
        depth = _load_depth(config, solid)
    else:
        depth = initial_depth(config, solid)
    if solid.all():
        raise StateError("obstacles cover the whole domain: at least one cell must be open")
    return State.from_depth(depth, base, solid)


def _load_depth(config: Config, solid) -> np.ndarray:
    f = config.initial.file
    if not f:
        raise ConfigError("initial.file is empty: kind = 'file' needs the path of a .npy array of depth")
    from chuteflow.geometry.files import load_npy

    depth = load_npy(f, key="initial.file", shape=(config.grid.ny, config.grid.nx)).astype(np.float64)
    return np.where(solid, 0.0, depth)


def memory_needed(config: Config) -> int:
    """Bytes a run of ``config`` holds at its peak, estimated per cell: the state (int64 height
    and base, float64 vx and vy, bool solid: 33 B), the kernel's deposit buffer (8 B), the
    float fields the state is built from (48 B), and a snapshot being written, twice (its
    fields as float64, plus velocity and flux fields when written)."""
    run = config.run
    snapshot = 16 + (16 if run.velocity else 0) + (40 if run.flux else 0)
    per_cell = 33 + 8 + 48 + 2 * snapshot
    return config.grid.ny * config.grid.nx * per_cell


def memory_available() -> int | None:
    """Bytes this process can still get: the least of MemAvailable, the cgroup's limit and the
    address-space limit (None where none is known)."""
    import resource

    found = []
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                found.append(int(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit != "max":
            used = int(Path("/sys/fs/cgroup/memory.current").read_text())
            found.append(int(limit) - used)
    except (OSError, ValueError):
        pass
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        try:
            vm = next(int(line.split()[1]) * 1024 for line in Path("/proc/self/status").read_text().splitlines()
                      if line.startswith("VmSize:"))
        except (OSError, StopIteration, ValueError):
            vm = 0
        found.append(soft - vm)
    return max(0, min(found)) if found else None


def check_memory(config: Config) -> None:
    """Refuse up front a grid whose run needs more memory than the machine has."""
    need, have = memory_needed(config), memory_available()
    if have is not None and need > have:
        gib = 2.0**30
        raise ConfigError(f"grid {config.grid.ny}x{config.grid.nx} needs about {need / gib:.2f} GiB of memory, "
                          f"this machine has {have / gib:.2f} GiB available; choose a smaller grid")


class Model:
    """The automaton: ``config`` + ``state`` + ``step``.

    >>> m = Model(load_config("fig2"))          # doctest: +SKIP
    >>> m.step(100); m.state.budget().error      # doctest: +SKIP
    0
    """

    def __init__(self, config: Config | None = None, *, state: State | None = None, kernel: str = "compiled"):
        config = config if config is not None else load_config()
        if config.rules.phi > 0:
            from chuteflow.inclination import resolve_incline

            config = resolve_incline(config)
        self.config = config
        if kernel not in KERNELS:
            raise ConfigError(f"kernel = '{kernel}' is not allowed: expected one of {', '.join(KERNELS)}")
        self.kernel = kernel
        self.params = StepParams.from_config(self.config)
        self.state = state if state is not None else build_state(self.config)
        if self.state.shape != (self.config.grid.ny, self.config.grid.nx):
            raise StateError(f"state shape {self.state.shape} does not match the grid (ny, nx) = ({self.config.grid.ny}, {self.config.grid.nx})")
        if state is not None:
            check_memory(self.config)
            check_state(state, None, self.state.shape)
        self._packed = self.params.packed()

    def step(self, n: int = 1, *, diagnostics: dict | None = None) -> None:
        """Advance ``n`` steps in place. ``diagnostics``, if a dict, receives the last step's
        ``moved`` (fixed-point amount emitted per cell), ``hop_x`` and ``hop_y``."""
        if n <= 0:
            return
        s = self.state
        if self.kernel == "reference":
            for k in range(n):
                r = reference_step(s.height, s.base, s.solid, s.vx, s.vy, s.inflow_memory, s.step, self.params)
                s.height, s.vx, s.vy, s.inflow_memory = r.height, r.vx, r.vy, r.inflow_memory
                s.inflow += r.inflow
                s.outflow += r.outflow
                s.step += 1
                if diagnostics is not None and k == n - 1:
                    diagnostics.update(moved=r.moved, hop_x=r.hop_x, hop_y=r.hop_y)
            return
        from chuteflow.kernels.compiled import advance

        fp, ip = self._packed
        threads = self.config.run.threads
        _set_threads(threads)
        inflow, out = advance(s.height, s.base, s.solid, s.vx, s.vy, s.inflow_memory, s.step, n, fp, ip,
                              diag=diagnostics)
        s.inflow += inflow
        s.outflow += out
        s.step += n

    def __repr__(self) -> str:
        from chuteflow.io.summary import model_summary

        return model_summary(self)


def _set_threads(threads: int) -> None:
    import numba

    n = threads if threads > 0 else numba.config.NUMBA_NUM_THREADS
    n = min(n, numba.config.NUMBA_NUM_THREADS)
    if numba.get_num_threads() != n:
        numba.set_num_threads(n)
