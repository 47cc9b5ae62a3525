"""The model: a configuration, the state it acts on, and the step that advances it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from chuteflow.config import Config, load_config
from chuteflow.errors import ConfigError, StateError
from chuteflow.geometry import initial_depth, obstacle_mask, tilted_base
from chuteflow.kernels import StepParams
from chuteflow.kernels.fixedpoint import INV_SCALE, MAX_ABS_HEIGHT
from chuteflow.kernels.reference import reference_step
from chuteflow.state import State

KERNELS = ("compiled", "reference")


def build_state(config: Config) -> State:
    """The state at step 0 described by a configuration (base, obstacles, initial surface)."""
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
    try:
        depth = np.load(Path(f), allow_pickle=False).astype(np.float64)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"initial.file = '{f}': cannot be read as a .npy array ({exc.__class__.__name__})") from None
    shape = (config.grid.ny, config.grid.nx)
    if depth.shape != shape:
        raise ConfigError(f"initial.file = '{f}': shape {depth.shape} does not match the grid (ny, nx) = {shape}")
    return np.where(solid, 0.0, depth)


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
                _check_range(s)
                if diagnostics is not None and k == n - 1:
                    diagnostics.update(moved=r.moved, hop_x=r.hop_x, hop_y=r.hop_y)
            return
        from chuteflow.kernels.compiled import advance

        fp, ip = self._packed
        threads = self.config.run.threads
        _set_threads(threads)
        # The kernel adds int64 heights without checking: the run goes in chunks, each short
        # enough that, at 8x the growth seen in the last one, no height can pass from inside
        # the fixed-point range (|Z| < HEIGHT_LIMIT) to the int64 limit (2 * HEIGHT_LIMIT)
        # before the check that follows it.
        left, chunk = n, min(n, _FIRST_CHUNK)
        peak = _peak(s)
        while left > 0:
            c = min(chunk, left)
            inflow, out = advance(s.height, s.base, s.solid, s.vx, s.vy, s.inflow_memory, s.step, c, fp, ip,
                                  diag=diagnostics if c == left else None)
            s.inflow += inflow
            s.outflow += out
            s.step += c
            left -= c
            new_peak = _check_range(s)
            rate = max(new_peak - peak, inflow, 0) / c
            peak = new_peak
            chunk = max(1, min(2 * c, int(HEIGHT_LIMIT / (8.0 * rate + 1.0))))

    def __repr__(self) -> str:
        from chuteflow.io.summary import model_summary

        return model_summary(self)


#: every |height| stays below this (fixed-point units: MAX_ABS_HEIGHT = 2**38 h.u.)
HEIGHT_LIMIT = 2**62
_FIRST_CHUNK = 64


def _peak(s: State) -> int:
    return max(abs(int(s.height.max())), abs(int(s.height.min())))


def _check_range(s: State) -> int:
    """The largest |height| (units); a clean error once it leaves the fixed-point range."""
    peak = _peak(s)
    if peak >= HEIGHT_LIMIT:
        raise StateError(f"at step {s.step} a height reached {peak * INV_SCALE:.3g} h.u.: beyond the fixed-point "
                         f"range (|Z| < 2^38 = {MAX_ABS_HEIGHT:.3g} h.u.); the run is stopped (more material "
                         f"comes in than the grid can hold)")
    return peak


def _set_threads(threads: int) -> None:
    import numba

    n = threads if threads > 0 else numba.config.NUMBA_NUM_THREADS
    n = min(n, numba.config.NUMBA_NUM_THREADS)
    if numba.get_num_threads() != n:
        numba.set_num_threads(n)
