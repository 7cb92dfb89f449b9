"""Angle snapping: a decimal within SNAP_TOLERANCE rad of k·π/12 is read as that multiple."""

from __future__ import annotations

import math
from typing import NamedTuple

SNAP_TOLERANCE = 1e-6  # rad
SNAP_STEPS = 12  # snap to multiples of π/SNAP_STEPS
_ROUNDING = 1e-12  # a snap smaller than this only undoes the rounding of a double


class Snap(NamedTuple):
    """``angle`` ≈ ``steps``·π/SNAP_STEPS; ``noted`` when it moves more than a double's rounding."""

    steps: int
    noted: bool

    @property
    def text(self) -> str:
        """The multiple as a reduced expression: "pi/2", "-pi", "5*pi/12"."""
        divisor = math.gcd(abs(self.steps), SNAP_STEPS)
        numerator, denominator = self.steps // divisor, SNAP_STEPS // divisor
        head = {1: "pi", -1: "-pi"}.get(numerator, f"{numerator}*pi")
        return head if denominator == 1 else f"{head}/{denominator}"

    @property
    def double(self) -> float:
        return self.steps * math.pi / SNAP_STEPS


def snap(angle: float) -> Snap | None:
    """The non-zero multiple of π/SNAP_STEPS that ``angle`` (rad) is within SNAP_TOLERANCE
    of, or None."""
    if not math.isfinite(angle):
        return None
    steps = round(angle * SNAP_STEPS / math.pi)
    distance = abs(angle - steps * math.pi / SNAP_STEPS)
    if steps == 0 or distance > SNAP_TOLERANCE:
        return None
    return Snap(steps, distance > _ROUNDING)


def snapped_double(angle: float) -> float:
    """``angle`` (rad) as derive reads it, as a double: k·π/12 when it snaps."""
    found = snap(angle)
    return angle if found is None else found.double
