"""The record of one ``derive verify`` comparison, and the tolerances and steps both halves use."""

from __future__ import annotations

from dataclasses import dataclass

EXACT_TOLERANCE = 1e-9
FD_TOLERANCE = 1e-6
FD_STEP = 1e-5  # rad for revolute joints, × L for prismatic ones
POTENTIAL_STEP = 1e-3  # the same, for the fourth-order differences of the potential energy


@dataclass(frozen=True)
class Comparison:
    """The largest relative disagreement of one quantity between a path and the reference."""

    pair: str
    quantity: str
    largest: float
    tolerance: float

    @property
    def ok(self) -> bool:
        return self.largest <= self.tolerance  # NaN fails

