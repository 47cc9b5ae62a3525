"""Base setups that the case studies compose from.

``chute``: the channel of sections 3.1-3.3 (alpha 0.04, beta 0.07, nu 0.565, no diffusion),
inlet on the upstream edge holding depth 10, free outflow downstream, no-flux sides. Its base is
flat: the case studies incline it with ``rules.phi`` (the ratio to the measured stall
inclination, which sets ``rules.base_slope``) or ``rules.base_slope`` directly (section 3.1.1:
"All other cases reported here use only the base height to produce an incline").
``periodic``: a doubly periodic patch.
"""

from chuteflow.scenarios import register

register(
    "periodic", figure="", description="doubly periodic patch (base for Figs. 2-3)",
    grid={"nx": 50, "ny": 50},
    boundary={"left": "periodic", "right": "periodic", "top": "periodic", "bottom": "periodic"},
)

register(
    "chute", figure="", description="channel fed at depth 10 at the top, free outflow at the bottom, no-flux sides; its base is flat until rules.phi or rules.base_slope tilts it (base for Figs. 4-8)",
    rules={"alpha": 0.04, "beta": 0.07, "nu": 0.565, "delta": 0.0},
    boundary={"left": "no_flux", "right": "no_flux", "top": "inflow_depth", "bottom": "free_outflow", "inflow_depth": 10.0},
    initial={"kind": "flat", "depth": 10.0},
)
