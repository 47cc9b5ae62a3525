"""The protocol every case study follows."""

from __future__ import annotations

import importlib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence


@dataclass
class Claim:
    """One claim of the paper beside what chuteflow measured for it."""

    figure: str
    claim: str
    paper: str
    measured: Any
    holds: bool
    detail: str = ""

    def to_dict(self) -> dict:
        d = asdict(self)
        d["holds"] = bool(self.holds)
        return d


@dataclass
class CaseResult:
    figure: str
    title: str
    claims: list[Claim]
    images: dict[str, Path] = field(default_factory=dict)   # caption -> image path (PNG)
    notes: str = ""
    elapsed_s: float = 0.0


@dataclass(frozen=True)
class Case:
    """``run(out_dir, fast=..., overrides=[...]) -> CaseResult``; ``fast`` is the CI-sized run."""

    figure: str
    title: str
    run: Callable[..., CaseResult]


CASES: dict[str, Case] = {}
_CASE_MODULES = ("chuteflow.reproduction.fig2_4", "chuteflow.reproduction.fig5_8")


def register_case(figure: str, title: str):
    def deco(fn):
        CASES[figure] = Case(figure, title, fn)
        return fn
    return deco


def cases() -> dict[str, Case]:
    for mod in _CASE_MODULES:
        importlib.import_module(mod)  # each registers its cases
    return dict(CASES)


def run_cases(figures: Sequence[str] | None, out: Path, *, fast: bool = False, overrides=()) -> list[CaseResult]:
    allc = cases()
    chosen = list(allc) if not figures else list(figures)
    results = []
    for f in chosen:
        results.append(allc[f].run(out, fast=fast, overrides=list(overrides)))
    return results
