"""Base setups that the case studies compose from.

``chute``: the inclined chute of sections 3.1-3.3 (alpha 0.04, beta 0.07, nu 0.565, no
diffusion), inlet on the upstream edge, free outflow downstream, the incline made by the base
(section 3.1.1: "All other cases reported here use only the base height to produce an incline").
``periodic``: a doubly periodic patch.
"""

from chuteflow.scenarios import register

register(
    "periodic", figure="", description="doubly periodic patch (base for Figs. 2-3)",
    grid={"nx": 50, "ny": 50},
    boundary={"left": "periodic", "right": "periodic", "top": "periodic", "bottom": "periodic"},
)

register(
    "chute", figure="", description="inclined chute fed at the top, free outflow at the bottom (base for Figs. 4-8)",
    rules={"alpha": 0.04, "beta": 0.07, "nu": 0.565, "delta": 0.0},
    boundary={"left": "no_flux", "right": "no_flux", "top": "inflow_depth", "bottom": "free_outflow", "inflow_depth": 10.0},
    initial={"kind": "flat", "depth": 10.0},
)
