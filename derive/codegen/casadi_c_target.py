"""CasADi C target: C source for the CasADi module's Functions, by ``casadi.CodeGenerator``.

There is no template: the text of the generated CasADi module (the ``casadi`` target) is
executed in a fresh namespace and its ``casadi.Function`` objects are handed to CasADi's
own code generator, so the C computes exactly what the Python module computes. The files
are ``kinematics_casadi.c`` and its header ``kinematics_casadi.h``; every Function keeps its
name as the exported C symbol (``forward``, ``forward_n_in``, …, as ``casadi.external``
expects) and CasADi's internal symbols carry the prefix ``<robot>_kinematics_``.
Beside each Function ``f`` the C holds its forward and reverse sensitivities ``fwd1_f`` and
``adj1_f`` and the forward sensitivity of the reverse one, ``fwd1_adj1_f`` — the symbols
``casadi.external`` looks for — so a loaded Function is differentiable to second order with
exact derivatives (an ``Opti`` problem with IPOPT's exact Hessian) instead of failing with
"Derivatives cannot be calculated".
Compile and load them with :mod:`derive.compiled.functions`.
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import casadi

C_STEM = "kinematics_casadi"


def casadi_c_files(
    module_text: str, function_names: Sequence[str], robot_name: str, banner: str
) -> dict[str, str]:
    """C source and header of the Functions ``function_names`` of a generated CasADi module.

    Args:
        module_text: the text of a generated ``kinematics_casadi.py``.
        function_names: its module-level ``casadi.Function`` names, in output order.
        robot_name: the robot's name; prefixes CasADi's internal C symbols.
        banner: comment lines put first in both files (the DO-NOT-EDIT header).

    Returns:
        File name → text: ``kinematics_casadi.c`` and ``kinematics_casadi.h``.
    """
    namespace: dict[str, Any] = {"__name__": C_STEM}
    exec(compile(module_text, f"{C_STEM}.py", "exec"), namespace)  # noqa: S102 - our own output
    generator = casadi.CodeGenerator(
        f"{C_STEM}.c", {"with_header": True, "prefix": f"{robot_name}_kinematics"}
    )
    for name in function_names:
        add_with_derivatives(generator, namespace[name])
    with tempfile.TemporaryDirectory(prefix="derive-casadi-c-") as folder:
        generator.generate(f"{folder}/")
        return {
            f"{C_STEM}{suffix}": f"{banner}\n"
            + (Path(folder) / f"{C_STEM}{suffix}").read_text(encoding="utf-8")
            for suffix in (".c", ".h")
        }


def add_with_derivatives(generator: casadi.CodeGenerator, function: casadi.Function) -> None:
    """Add ``function`` and the derivatives ``casadi.external`` needs for second order.

    ``fwd1_<name>`` (one forward direction), ``adj1_<name>`` (one adjoint direction) and
    ``fwd1_adj1_<name>`` (forward over reverse): CasADi builds Jacobians, gradients and
    Hessians of an external Function from these (several directions by repeated calls).
    Forward over reverse keeps the C a few times the size of the Function's own, where the
    Jacobian of the Jacobian would be about twenty times (6 MB for the Puma 560's dynamics).
    The Function and its two first-order sensitivities carry their Jacobians' sparsity
    (``with_jac_sparsity``): that of ``adj1_<name>`` is the Hessian's, so CasADi's Jacobians
    and Hessians of the loaded Function are as sparse as those of the SX Function (without
    it, dense: 324 against 178 nonzeros for the Hessian of λᵀτ of the Puma 560).
    """
    reverse = function.reverse(1)
    for member, sparsity in ((function, True), (function.forward(1), True), (reverse, True),
                             (reverse.forward(1), False)):
        generator.add(member, sparsity)
