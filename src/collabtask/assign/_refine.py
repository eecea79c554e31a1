"""Refinement of chosen constraint values between sample points (placeholder, see docs)."""

from __future__ import annotations

from ._model import Assignment, Prepared

__all__ = ["refine_solution"]


def refine_solution(prepared: Prepared, chosen: list[Assignment]) -> list[Assignment]:
    """Return ``chosen`` unchanged (refinement not implemented yet)."""
    del prepared
    return chosen
