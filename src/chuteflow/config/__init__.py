"""Configuration: one declared source of every parameter (:mod:`.parameters`) and its loading."""

from chuteflow.config.loading import (
    apply_overrides, config_from_dict, config_to_toml, load_config, load_scenario, read_toml,
)
from chuteflow.config.parameters import SECTIONS, Config

__all__ = ["Config", "SECTIONS", "load_config", "load_scenario", "config_from_dict", "apply_overrides", "config_to_toml", "read_toml"]
