"""The work budget of one robot's derivation: a clear stop instead of a run without end.

A robot file within the documented bounds (64 joints) can describe a chain whose closed forms
grow exponentially: where no two joint axes are parallel, the written-out entries of H_0^i
and J about double with every joint. :mod:`derive.symbolic.kinematics` therefore writes such a chain
in its recursive form (H_0^i = H_0^{i-1} A_i in intermediate symbols) once its closed forms
pass ``kinematics.RECURSIVE_MIN_OPERATIONS``, far below this budget, so the derivation and
the generated code stay linear in the number of joints. Two limits remain as the safety net
and stop a derivation with one clear line (a :class:`BudgetError`, which the command line
reports like any bad robot file, exit code 2):

- ``MAX_OPERATIONS``: no frame or Jacobian entry, and no definition of the recursive form,
  may have more operations written out (a deterministic measure,
  :func:`derive.symbolic.kinematics.operation_count`, checked link by link, so the same file always
  succeeds or always stops, and stops as soon as an entry is too large);
- ``MAX_SECONDS``: the wall time of the whole derivation, checked at the same points and in
  the dynamics and code generation, a safety net for what the operation count does not
  foresee.

A derivation opens its budget with :func:`derivation` (re-entrant: an inner call uses the
outer budget, so rendering can hold one budget across the derivation, the CSE and the
printers); :func:`check` tests the active budget and does nothing outside one. Folding angle
sums (``TR10i``) compares the terms of a sum pairwise; :meth:`Budget.may_fold` caps the total
of those comparisons (``MAX_FOLDING_WORK``), after which sums are left as they are — also
deterministic, since the derivation visits the entries in a fixed order.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from contextvars import ContextVar
from dataclasses import dataclass, field

from derive.model.robot import Robot, RobotFileError

MAX_OPERATIONS = 1_000_000
MAX_SECONDS = 300.0
MAX_FOLDING_WORK = 200_000  # sum over the folded sums of (number of terms)²


class BudgetError(RobotFileError):
    """The derivation needs more operations or time than its budget allows."""


@dataclass
class Budget:
    """The limits of one derivation and what it has used of them."""

    path: str
    max_operations: int
    max_seconds: float
    folding_left: int
    started: float = field(default_factory=time.monotonic)

    def check(self, what: str, operations: int | None = None) -> None:
        """:class:`BudgetError` when ``operations`` (of ``what``, e.g. ``"H_0^13"``) exceed
        the limit or the derivation has run out of time."""
        if operations is not None and operations > self.max_operations:
            raise BudgetError(
                f"{self.path}: this chain needs more than {self.max_operations:,} operations "
                f"({what} has {operations:,} written out), so derive stops rather than run for "
                "minutes or hours; shorten the chain or derive it in parts"
            )
        elapsed = time.monotonic() - self.started
        if elapsed > self.max_seconds:
            raise BudgetError(
                f"{self.path}: the derivation needs more than {self.max_seconds:.0f} s (stopped "
                f"at {what} after {elapsed:.0f} s); shorten the chain or derive it in parts"
            )

    def may_fold(self, terms: int) -> bool:
        """Whether a sum of ``terms`` terms may still be folded; spends the work if so."""
        work = terms * terms
        if work > self.folding_left:
            self.folding_left = 0
            return False
        self.folding_left -= work
        return True


_ACTIVE: ContextVar[Budget | None] = ContextVar("derive_budget", default=None)


@contextlib.contextmanager
def derivation(robot: Robot) -> Iterator[Budget]:
    """The budget of ``robot``'s derivation for the block: a new one, or the active one when
    the block runs inside another derivation's budget."""
    active = _ACTIVE.get()
    if active is not None:
        yield active
        return
    budget = Budget(path=robot.source.path, max_operations=MAX_OPERATIONS,
                    max_seconds=MAX_SECONDS, folding_left=MAX_FOLDING_WORK)
    token = _ACTIVE.set(budget)
    try:
        yield budget
    finally:
        _ACTIVE.reset(token)


def active() -> Budget | None:
    """The budget of the derivation in progress, if any."""
    return _ACTIVE.get()


def check(what: str, operations: int | None = None) -> None:
    """:meth:`Budget.check` on the active budget; nothing outside a derivation."""
    budget = _ACTIVE.get()
    if budget is not None:
        budget.check(what, operations)


def may_fold(terms: int) -> bool:
    """:meth:`Budget.may_fold` on the active budget; always True outside a derivation."""
    budget = _ACTIVE.get()
    return budget is None or budget.may_fold(terms)
