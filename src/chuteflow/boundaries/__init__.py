"""Boundary status of an edge: a small closed vocabulary (section 2.3 of the paper).

Each of the four edges carries one :class:`BoundaryKind`. The integer codes are what the
compiled kernel and the reference implementation switch on; their meaning is stated in
``docs/model.md`` ("Boundaries").
"""

from __future__ import annotations

from enum import Enum


class BoundaryKind(str, Enum):
    """What an edge does to gradients and to hops that cross it."""

    periodic = "periodic"                  #: wraps to the opposite edge
    no_flux = "no_flux"                    #: zero gradient toward the wall; hops stop at the edge cell
    stress_free = "stress_free"            #: mirror ghost; hops reflect back an equal distance
    wall_friction = "wall_friction"        #: no_flux plus the streamwise slope of wall cells reduced
    no_slip = "no_slip"                    #: no_flux plus no streamwise motion at wall cells
    inflow_gradient = "inflow_gradient"    #: upstream ghost row a fixed gradient above row 0
    inflow_depth = "inflow_depth"          #: upstream ghost row holding a constant depth
    inflow_height = "inflow_height"        #: upstream ghost row at a constant surface height
    outflow_gradient = "outflow_gradient"  #: downstream ghost row a fixed gradient below the last row
    free_outflow = "free_outflow"          #: downstream ghost always lower: material falls off

    @property
    def code(self) -> int:
        return CODES[self]


CODES: dict[BoundaryKind, int] = {kind: i for i, kind in enumerate(BoundaryKind)}

PERIODIC = CODES[BoundaryKind.periodic]
NO_FLUX = CODES[BoundaryKind.no_flux]
STRESS_FREE = CODES[BoundaryKind.stress_free]
WALL_FRICTION = CODES[BoundaryKind.wall_friction]
NO_SLIP = CODES[BoundaryKind.no_slip]
INFLOW_GRADIENT = CODES[BoundaryKind.inflow_gradient]
INFLOW_DEPTH = CODES[BoundaryKind.inflow_depth]
INFLOW_HEIGHT = CODES[BoundaryKind.inflow_height]
OUTFLOW_GRADIENT = CODES[BoundaryKind.outflow_gradient]
FREE_OUTFLOW = CODES[BoundaryKind.free_outflow]

#: kinds that only make sense on the cross-stream (left/right) edges
X_ONLY_KINDS = frozenset({BoundaryKind.wall_friction, BoundaryKind.no_slip})
#: kinds allowed only on the upstream edge
Y_TOP_KINDS = frozenset({BoundaryKind.inflow_gradient, BoundaryKind.inflow_depth, BoundaryKind.inflow_height})
#: kinds allowed only on the downstream edge
Y_BOTTOM_KINDS = frozenset({BoundaryKind.outflow_gradient, BoundaryKind.free_outflow})

__all__ = ["BoundaryKind", "CODES", "X_ONLY_KINDS", "Y_TOP_KINDS", "Y_BOTTOM_KINDS"]
