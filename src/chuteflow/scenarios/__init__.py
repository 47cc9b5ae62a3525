"""Preset scenarios: the paper's case studies as a base setup plus overrides."""

from __future__ import annotations

from chuteflow.errors import ConfigError

_REGISTRY: dict[str, dict] = {}


def scenario_dict(name: str) -> dict:
    try:
        return _REGISTRY[name]
    except KeyError:
        known = ", ".join(sorted(_REGISTRY)) or "none"
        raise ConfigError(f"'{name}' is neither an existing configuration file nor a scenario (scenarios: {known})") from None
