"""Name rules of robot files: identifiers safe in generated code, LaTeX symbols, defaults."""

from __future__ import annotations

import builtins
import keyword
import re
from typing import NamedTuple

from derive.model.expression import RESERVED_NAMES

ROBOT_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")
IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
MAX_NAME = 32  # characters of a joint or parameter name
# Names the generated modules use themselves: arguments, imports, module constants,
# functions and output arrays (joint names become local variables beside them).
GENERATED_NAMES = frozenset(
    "q qd params np numpy casadi ca math out typing annotations ArrayLike SX MX DM Function "
    "DOF JOINT_NAMES JOINT_TYPES LENGTH_UNIT PARAMETER_NAMES PARAMETER_DEFAULTS "
    "transforms forward jacobian twist transforms_parametric forward_parametric "
    "jacobian_parametric twist_parametric "
    "J xi T_0_i T_0_n "
    "qdd tau SI_SCALE JOINT_LIMITS VELOCITY_LIMITS EFFORT_LIMITS "
    "inverse_dynamics mass_matrix coriolis gravity friction forward_dynamics kinetic_energy "
    "potential_energy M C g tau_f E_kin E_pot "
    "jacobian_dot tool_acceleration jacobian_dot_parametric tool_acceleration_parametric Jd xid "
    "evaluate_batch position_error orientation_error yaw_error "
    "regressor base_regressor base_parameters regressor_parametric Y Y_b beta "
    "inverse_dynamics_parametric mass_matrix_parametric coriolis_parametric gravity_parametric "
    "friction_parametric forward_dynamics_parametric kinetic_energy_parametric "
    "potential_energy_parametric "
    "DYNAMIC_PARAMETER_NAMES DYNAMIC_PARAMETERS BASE_PARAMETER_NAMES BASE_PARAMETERS "
    "inverse_dynamics_derivatives forward_dynamics_derivatives "
    "inverse_dynamics_derivatives_parametric forward_dynamics_derivatives_parametric "
    "dtau dtau_dq dtau_dqd dqdd_dq dqdd_dqd dqdd_dtau "
    "rigid_body_dynamics nonlinear_effects friction_smooth inverse_dynamics_smooth "
    "rigid_body_dynamics_parametric nonlinear_effects_parametric friction_smooth_parametric "
    "inverse_dynamics_smooth_parametric epsilon tau_rb h "
    "inverse_kinematics inverse_kinematics_branch inverse_kinematics_batch IK_SOLUTIONS "
    "IK_FREE_JOINT".split()
)
GREEK_LETTERS = (
    "alpha beta gamma delta epsilon varepsilon zeta eta theta vartheta iota kappa lambda mu "
    "nu xi pi varpi rho varrho sigma varsigma tau upsilon phi varphi chi psi omega "
    "Gamma Delta Theta Lambda Xi Pi Sigma Upsilon Phi Psi Omega"
).split()
LATEX_SYMBOL = re.compile(
    r"(?:[A-Za-z]|\\(?:" + "|".join(GREEK_LETTERS) + r"))"
    r"'{0,3}"
    r"(?:_(?:[A-Za-z0-9]|\{[A-Za-z0-9]{1,8}\}))?\Z"
)
_IDENTIFIER_RULE = ("an ASCII identifier of at most 32 characters: a letter, then letters, "
                    "digits or _")


class NameProblem(NamedTuple):
    """Why a name cannot be a joint or parameter: ``reason`` (what it is, for a rename
    note) and ``expected`` (what a robot file must give instead)."""

    reason: str
    expected: str


def name_problem(name: str) -> NameProblem | None:
    """Why ``name`` is not a joint or parameter name, or None when it is one."""
    if not IDENTIFIER.match(name):
        return NameProblem("not an ASCII identifier", _IDENTIFIER_RULE)
    if len(name) > MAX_NAME:
        return NameProblem(f"longer than {MAX_NAME} characters", _IDENTIFIER_RULE)
    if keyword.iskeyword(name) or keyword.issoftkeyword(name):
        return NameProblem("a Python keyword", "a name that is not a Python keyword")
    if hasattr(builtins, name):
        return NameProblem("a Python builtin", "a name that is not a Python builtin")
    if name in RESERVED_NAMES or name in GENERATED_NAMES:
        return NameProblem("a name derive's generated code uses",
                           "a name not used by derive itself ("
                           + ", ".join(sorted(RESERVED_NAMES | GENERATED_NAMES)) + ")")
    return None


def default_latex(name: str) -> str:
    """LaTeX symbol for a name: ``phi`` → ``\\phi``, ``d1`` → ``d_{1}``, ``theta_2`` → ``\\theta_{2}``."""
    match = re.fullmatch(r"([A-Za-z]+?)_?(\d*)", name)
    if match is None:
        return r"\mathrm{" + name.replace("_", r"\_") + "}"
    stem, digits = match.groups()
    head = "\\" + stem if stem in GREEK_LETTERS else stem
    if len(stem) > 1 and stem not in GREEK_LETTERS:
        head = r"\mathrm{" + stem + "}"
    return head + (f"_{{{digits}}}" if digits else "")


def same_symbol_key(latex: str) -> str:
    """``latex`` with single-character braced subscripts unbraced: ``d_{1}`` → ``d_1``."""
    return re.sub(r"_\{(.)\}", r"_\1", latex)
