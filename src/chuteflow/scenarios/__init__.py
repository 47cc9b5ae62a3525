"""Preset scenarios: the paper's case studies, each a base setup plus a few overrides.

A scenario is registered with :func:`register` as ``(base, overrides)``; :func:`scenario_dict`
resolves the chain of bases into one nested mapping, so a preset is a composition, not a copy.
``chuteflow scenarios`` lists them with the figure each reproduces.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field

from chuteflow.errors import ConfigError



@dataclass(frozen=True)
class Scenario:
    name: str
    figure: str
    description: str
    base: str | None = None
    overrides: dict = field(default_factory=dict)


_REGISTRY: dict[str, Scenario] = {}
_PRESET_MODULES = ("chuteflow.scenarios.base", "chuteflow.scenarios.presets_fig2_4", "chuteflow.scenarios.presets_fig5_8")
_loaded = False


def register(name: str, *, figure: str = "", description: str = "", base: str | None = None, **overrides) -> Scenario:
    """Register a scenario. ``overrides`` are ``section={key: value}`` mappings (or top-level
    ``name``/``description`` strings) applied on top of ``base``."""
    sc = Scenario(name, figure, description, base, overrides)
    _REGISTRY[name] = sc
    return sc


def _load():
    global _loaded
    if _loaded:
        return
    _loaded = True
    for mod in _PRESET_MODULES:
        importlib.import_module(mod)  # each registers its presets


def scenarios() -> dict[str, Scenario]:
    """All registered scenarios, by name."""
    _load()
    return dict(_REGISTRY)


def _merge(a: dict, b: dict) -> dict:
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in a.items()}
    for k, v in b.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = {**out[k], **v}
        else:
            out[k] = v
    return out


def scenario_dict(name: str) -> dict:
    """The nested configuration mapping of a scenario, bases resolved."""
    _load()
    if name not in _REGISTRY:
        known = ", ".join(sorted(_REGISTRY)) or "none"
        raise ConfigError(f"'{name}' is neither an existing configuration file nor a scenario (scenarios: {known})")
    chain: list[Scenario] = []
    sc: Scenario | None = _REGISTRY[name]
    while sc is not None:
        chain.append(sc)
        sc = _REGISTRY[sc.base] if sc.base else None
    data: dict = {}
    for s in reversed(chain):
        data = _merge(data, s.overrides)
    data.setdefault("name", name)
    data["name"] = name
    if chain[0].description:
        data.setdefault("description", chain[0].description)
    return data


__all__ = ["Scenario", "register", "scenarios", "scenario_dict"]
