"""Readable one-screen summaries of a model, a simulation and a run."""

from __future__ import annotations


def _rules_line(config) -> str:
    r = config.rules
    parts = [f"alpha={r.alpha:g}", f"beta={r.beta:g}", f"nu={r.nu:g}"]
    if r.delta:
        parts.append(f"delta={r.delta:g}")
    if r.g0:
        parts.append(f"g0={r.g0:g}x{r.g0_scale:g}")
    if r.base_slope:
        parts.append(f"base_slope={r.base_slope:g}")
    if r.rough_bottom:
        parts.append(f"rough_bottom({r.rough_rule.value})")
    if r.wall_friction:
        parts.append(f"wall_friction={r.wall_friction:g}")
    parts.append(f"hop={r.rounding.value}")
    return ", ".join(parts)


def model_summary(model) -> str:
    c, s = model.config, model.state
    b = c.boundary
    bud = s.budget()
    return "\n".join([
        f"chuteflow Model '{c.name}': grid ny={c.grid.ny} (streamwise) x nx={c.grid.nx} (cross-stream), step {s.step}",
        f"  rules:      {_rules_line(c)}",
        f"  boundaries: left={b.left.value}, right={b.right.value}, top={b.top.value}, bottom={b.bottom.value}",
        f"  obstacle:   {c.obstacle.kind.value} ({int(s.solid.sum())} solid cells)",
        f"  budget:     volume={bud.volume * 2.0**-24:.6g}, inflow={bud.inflow * 2.0**-24:.6g}, "
        f"outflow={bud.outflow * 2.0**-24:.6g}, error={bud.error} units",
    ])
