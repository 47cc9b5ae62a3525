"""Scenarios are configurations: list them, load one with overrides, look at it, validate it."""

import chuteflow
from chuteflow.config import config_to_toml

for name, sc in chuteflow.scenarios().items():
    print(f"{name:14s} Fig. {sc.figure or '-':3s} {sc.description[:60]}")

cfg = chuteflow.load_scenario("fig3b", overrides={"grid.nx": 32, "grid.ny": 32, "rules.delta": 0.0})
print(config_to_toml(cfg))
print(chuteflow.Simulation(cfg))            # grid, rules, boundaries, budget

try:
    chuteflow.load_scenario("fig3b", overrides={"rules.alpha": 2.0})
except chuteflow.errors.ConfigError as exc:  # one line that names the problem
    print("refused:", exc)
