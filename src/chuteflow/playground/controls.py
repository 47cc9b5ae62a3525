"""The page's controls, generated from the parameter declarations (chuteflow.config.parameters):
one control per declared parameter, with its bounds, units and doc, and when a change applies."""

from __future__ import annotations

from enum import Enum

from chuteflow.config.loading import field_bounds
from chuteflow.config.fields import field_kind
from chuteflow.config.parameters import EVENT_SECTIONS, SECTIONS

#: keys the page may not set: they name files on the server's disk
PATH_KEYS = ("initial.file", "obstacle.mask_file")
#: what a change does: 'live' (an event at the current step), 'reset' (restarts the run from
#: step 0 with the new value), 'record' (kept in the downloaded configuration; no effect on the field)
RESET_SECTIONS = ("grid", "initial", "obstacle")


def applies(key: str) -> str:
    section = key.split(".")[0]
    if section in EVENT_SECTIONS:
        return "live"
    if section in RESET_SECTIONS or key == "run.seed":
        return "reset"
    return "record"


def _kind(field) -> tuple[str, list | None]:
    kind, enum = field_kind(field)
    if enum is not None:
        return kind, [e.value for e in enum]
    return ("str" if kind == "other" else kind), None


def _slider_range(kind: str, lo, hi, default) -> tuple[float, float] | None:
    """The slider's span: the declared bounds when they are narrow (<= 10 wide), else a window
    of ten times the default's magnitude around it, inside the bounds (the number box next to
    the slider takes any allowed value)."""
    if kind not in ("float", "int") or lo is None or hi is None:
        return None
    if hi - lo <= 10:
        return float(lo), float(hi)
    mag = 10.0 * max(abs(float(default)), 1.0)
    a, b = max(float(lo), float(default) - mag), min(float(hi), float(default) + mag)
    return (a, b) if b > a else None


def control_schema() -> list[dict]:
    """Every declared parameter as a control description (JSON for the page)."""
    out = []
    for section, model in SECTIONS.items():
        for name, field in model.model_fields.items():
            key = f"{section}.{name}"
            kind, choices = _kind(field)
            lo, hi = field_bounds(section, name)
            default = field.default.value if isinstance(field.default, Enum) else field.default
            extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
            out.append({
                "key": key, "section": section, "name": name, "kind": kind, "choices": choices,
                "lo": lo, "hi": hi, "default": default, "units": extra.get("units", ""),
                "doc": field.description or "", "applies": applies(key),
                "slider": _slider_range(kind, lo, hi, default), "readonly": key in PATH_KEYS,
            })
    return out
