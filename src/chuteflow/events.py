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

from typing import Any, Iterable

import numpy as np

from chuteflow.config import Config, apply_overrides, config_from_dict
from chuteflow.config.parameters import EditKind, EventConfig
from chuteflow.errors import ConfigError
from chuteflow.geometry import tilted_base
from chuteflow.kernels.fixedpoint import to_fixed
from chuteflow.state import State


def without_events(config: Config) -> Config:
    return config.model_copy(update={"events": []}) if config.events else config


def changed_config(config: Config, parameter: str, value: Any) -> Config:
    """``config`` (its events left out) with one parameter changed, validated exactly as a
    ``--set section.key=value`` override is: a bad value raises the same one-line ConfigError."""
    data = without_events(config).to_dict()
    return config_from_dict(apply_overrides(data, {parameter: value}))


def check_events(config: Config) -> None:
    """Each event is valid where it applies: steps in order, cells on the grid, and every
    parameter change valid in the configuration it produces (one-line ConfigError naming it)."""
    ny, nx = config.grid.ny, config.grid.nx
    live = without_events(config)
    last = 0
    for i, ev in enumerate(config.events):
        where = f"events[{i}] (step {ev.step})"
        if ev.step < last:
            raise ConfigError(f"{where}: events must be in step order (the one before is at step {last})")
        last = ev.step
        for y, x in ev.cells:
            if not (0 <= y < ny and 0 <= x < nx):
                raise ConfigError(f"{where}: cell (y={y}, x={x}) is outside the grid (ny, nx) = ({ny}, {nx})")
        if ev.parameter:
            try:
                live = changed_config(live, ev.parameter, ev.value)
            except ConfigError as exc:
                raise ConfigError(f"{where}: {exc}") from None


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


def apply_event(config: Config, state: State | None, event: EventConfig) -> tuple[Config, int]:
    """The live configuration after ``event`` and the volume the event removed. ``config`` is the
    live (resolved, event-free) configuration; ``state`` is edited in place, or left alone when
    ``None`` (a checkpoint already holds the edits of the events before it)."""
    if event.obstacle is not EditKind.none:
        return config, (edit_obstacle(state, event.obstacle, event.cells) if state is not None else 0)
    new = changed_config(config, event.parameter, event.value)
    if new.rules.phi > 0:
        from chuteflow.inclination import resolve_incline

        try:
            new = resolve_incline(new)
        except RuntimeError as exc:  # the stall protocol finds no stall for these rules
            raise ConfigError(f"rules.phi = {new.rules.phi} cannot be resolved after {event.parameter} = "
                              f"{event.value!r}: {exc}") from None
    if state is not None and new.rules.base_slope != config.rules.base_slope:
        retilt(state, new.rules.base_slope)
    return new, 0
