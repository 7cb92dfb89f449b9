"""Code generation: target-neutral routines (``routine``) and one printer per target.

Adding a target touches nothing else:
1. write ``derive/codegen/<target>_target.py`` with a SymPy printer subclass and a
   ``<target>_context(kin, routines) -> dict`` that turns prepared routines into strings;
2. write the layout in ``templates/<target>/<artifact>.<ext>.jinja`` (no math in it);
3. register a :class:`Target` in ``TARGETS`` below and add ``tests/test_<target>_target.py``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from derive.codegen.numpy_target import numpy_context
from derive.codegen.routine import PreparedRoutine
from derive.kinematics import Kinematics


@dataclass(frozen=True)
class Target:
    """A generated artifact: its template, output file name, comment marker and context."""

    name: str
    template: str
    filename: str
    comment: str
    context: Callable[[Kinematics, tuple[PreparedRoutine, ...]], dict[str, Any]]


TARGETS: dict[str, Target] = {
    "numpy": Target(
        name="numpy",
        template="numpy/kinematics_numpy.py.jinja",
        filename="kinematics_numpy.py",
        comment="#",
        context=numpy_context,
    ),
}
