"""Changes made to a run while it goes on: the ``[[events]]`` of a configuration.

An event changes one ``[rules]`` or ``[boundary]`` parameter, or draws or erases obstacle cells,
when the run reaches its ``step`` (after that many steps, before the next one). The playground
(``chuteflow serve``) records every change made in the page as an event, so the configuration it
downloads replays the session exactly: ``chuteflow run`` applies the same changes at the same
steps through :class:`~chuteflow.model.Model`, and the final field is the one on screen, bit for
bit.

What an event does to the state (the only two edits; everything else is in the step's numbers):

* a parameter that tilts the base (``rules.base_slope``, or ``phi``/``incline`` through the stall
  protocol) re-tilts the base under the same depth field: ``Z += B_new - B_old``, so the
  material (and the volume) is unchanged, and the new base is bit-identical to the one a run
  started at that tilt builds;
* ``obstacle = "draw"`` makes cells solid: their material is removed and their velocity memory
  zeroed, and the budget's reference (the initial volume) is lowered by exactly the volume
  removed, so ``volume + outflow - inflow - initial`` stays zero to the last unit;
  ``obstacle = "erase"`` opens cells, empty and at rest.
"""

from __future__ import annotations

from typing import Callable, Iterable

import numpy as np

from chuteflow.config import Config
# checking the events is part of validating a configuration (chuteflow.config); kept importable here
from chuteflow.config.loading import changed_config, check_events, without_events  # noqa: F401
from chuteflow.config.parameters import EditKind, EventConfig
from chuteflow.errors import ConfigError
from chuteflow.geometry import tilted_base
from chuteflow.kernels.fixedpoint import to_fixed
from chuteflow.state import State


def edit_obstacle(state: State, kind: EditKind, cells: Iterable[tuple[int, int]]) -> int:
    """Draw (solid) or erase (open, empty) ``cells`` of ``state`` in place; returns the volume
    removed (fixed-point units), which the budget's initial volume no longer counts."""
    idx = np.unique(np.asarray(list(cells), dtype=np.int64).reshape(-1, 2), axis=0)  # a cell counts once
    y, x = idx[:, 0], idx[:, 1]
    removed = 0
    if kind is EditKind.draw:
        y, x = y[~state.solid[y, x]], x[~state.solid[y, x]]
        if y.size and np.count_nonzero(~state.solid) <= y.size:
            raise ConfigError("obstacle edit would make every cell solid: at least one cell must be open")
        removed = int((state.height[y, x] - state.base[y, x]).sum(dtype=np.int64))
        state.solid[y, x] = True
    else:
        y, x = y[state.solid[y, x]], x[state.solid[y, x]]
        state.solid[y, x] = False
    state.height[y, x] = state.base[y, x]
    state.vx[y, x] = 0.0
    state.vy[y, x] = 0.0
    state.initial_volume -= removed
    return removed


def retilt(state: State, base_slope: float) -> None:
    """Re-tilt the base under the same depth field (the material and the volume do not change)."""
    ny, nx = state.shape
    new = to_fixed(tilted_base(ny, nx, base_slope))
    state.height += new - state.base
    state.base = new


def apply_event(config: Config, state: State | None, event: EventConfig, *,
                resolve: Callable[[Config], Config] | None = None) -> tuple[Config, int]:
    """The live configuration after ``event`` and the volume the event removed. ``config`` is the
    live (resolved, event-free) configuration; ``state`` is edited in place, or left alone when
    ``None`` (a checkpoint already holds the edits of the events before it). With ``rules.phi``
    set, the tilt is resolved again by ``resolve`` (:func:`chuteflow.resolve_config`, handed
    down by the caller: events sit below the calibration, which builds models)."""
    if event.obstacle is not EditKind.none:
        return config, (edit_obstacle(state, event.obstacle, event.cells) if state is not None else 0)
    new = changed_config(config, event.parameter, event.value)
    if new.rules.phi > 0:
        if resolve is None:
            raise ConfigError(f"{event.parameter} = {event.value!r} at step {event.step} changes a configuration "
                              "with rules.phi set: the model needs resolve=chuteflow.resolve_config to resolve it")
        try:
            new = resolve(new)
        except ConfigError as exc:
            raise ConfigError(f"{exc} (after {event.parameter} = {event.value!r})") from None
    if state is not None and new.rules.base_slope != config.rules.base_slope:
        retilt(state, new.rules.base_slope)
    return new, 0
