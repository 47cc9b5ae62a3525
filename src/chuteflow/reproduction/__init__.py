"""Reproduction of the paper's case studies: cases, measured claims, and the report.

A *case* (one per figure) runs its scenario(s), measures, and returns :class:`Claim` objects
whose ``holds`` is computed from the measured value, never written by hand.
"""

from chuteflow.reproduction.base import CASES, Case, CaseResult, Claim, register_case

__all__ = ["Claim", "Case", "CaseResult", "CASES", "register_case"]
