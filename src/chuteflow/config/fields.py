"""What kind of value a declared parameter takes, read from its pydantic annotation (one
dispatch for the playground's controls, the sweep axes and the generated docs)."""

from __future__ import annotations

from enum import Enum
from typing import get_origin


def field_kind(field) -> tuple[str, type[Enum] | None]:
    """``(kind, enum class)`` of a pydantic field: kind is ``"choice"`` (with its enum class),
    ``"bool"``, ``"int"``, ``"float"``, ``"str"``, ``"list"`` or ``"other"``."""
    ann = field.annotation
    if isinstance(ann, type) and issubclass(ann, Enum):
        return "choice", ann
    for kind, t in (("bool", bool), ("int", int), ("float", float), ("str", str)):
        if ann is t:
            return kind, None
    if get_origin(ann) is list:
        return "list", None
    return "other", None
