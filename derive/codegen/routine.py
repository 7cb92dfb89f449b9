"""What to generate, independent of the target: routines with ordered inputs and shared terms.

The routines of a generated module (:mod:`derive.codegen.spec`'s :class:`Routine`): the
kinematics, the dynamics, the identification's (:mod:`derive.codegen.identification_routines`)
and the parametric twins. :func:`prepared_routines` turns them into the form every numeric
printer needs, parameters replaced by their default values and numbers as floats:

- a routine written in recorded definitions (the recursions: dynamics, derivatives,
  regressor, a long chain's kinematics) becomes a :class:`~derive.codegen.program.Program`
  (:func:`prepare_recorded`): constants folded and repeated terms shared as the program is
  read, in time linear in the definitions;
- a routine in closed form (a short chain's kinematics) gets its common subexpressions from
  SymPy's ``cse`` (:func:`prepare`) with canonical ordering and numbered symbols
  ``_t0, _t1, …``, so the generated text is byte-stable under any ``PYTHONHASHSEED``.
A robot with ``[parameters]`` also gets ``<name>_parametric`` routines that keep the
parameters as symbols and take their values as one more argument, ``params``.

Canonical ordering sorts the arguments of every sum and product by the size of their trees,
which is exponential in the chain length for an arm without parallel axes (its entries are
nested products). A routine with an entry of more than ``CANONICAL_MAX_OPERATIONS``
operations is therefore reduced in the arguments' stored order: SymPy keeps them sorted by
a structural comparison (``Basic.compare``), so the text stays byte-stable. Beyond
``OPT_CSE_MAX_OPERATIONS`` (a 12-joint arm without parallel axes) only repeated subtrees are
shared: SymPy's extra optimisation pass costs time in proportion to the written-out size.
:func:`prepare` also takes routines with definitions, for the inverse kinematics, whose
printers work on SymPy expressions.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping

import sympy as sp
from sympy.simplify.cse_main import tree_cse

from derive.codegen.derivative_routines import derivative_routines
from derive.codegen.friction_routines import friction_routines
from derive.codegen.identification_routines import Identification, identification_routines
from derive.codegen.program import DivisionByZero, program_of
from derive.codegen.spec import Argument, Output, PreparedRoutine, Routine
from derive.model.robot import Robot
from derive.symbolic import budget
from derive.symbolic.dynamics import Dynamics, DynamicsError, Quantity, rate_symbols
from derive.symbolic.jacobian_dot import jacobian_rate
from derive.symbolic.kinematics import FLOAT_DIGITS, Kinematics, operation_count, substitute
from derive.symbolic.recorder import is_trivial

CANONICAL_MAX_OPERATIONS = 2000
CHECK_EVERY = 200  # definitions or shared terms between two budget checks
OPT_CSE_MAX_OPERATIONS = 300_000


def kinematics_routines(kin: Kinematics) -> tuple[Routine, ...]:
    """The routines of the generated-module API: transforms, forward, jacobian, twist,
    jacobian_dot (J̇) and tool_acceleration (J q̈ + J̇ q̇)."""
    robot = kin.robot
    n_rows, dof = len(robot.joints), robot.dof
    q = Argument("q", kin.q, f"joint positions, rad (revolute) or {robot.length_unit} (prismatic)")
    qd = Argument(
        "qd",
        rate_symbols(kin, "qd"),
        f"joint velocities, rad/s or {robot.length_unit}/s",
    )
    jacobian_entries = tuple(kin.jacobian)
    # J q̇ row by row: a Matrix product would first convert every entry to a polynomial domain.
    twist_entries = tuple(
        sp.Add(*(kin.jacobian[row, k] * rate for k, rate in enumerate(qd.symbols)))
        for row in range(6)
    )
    qdd = Argument("qdd", rate_symbols(kin, "qdd"),
                   f"joint accelerations, rad/s² or {robot.length_unit}/s²")
    rate = jacobian_rate(kin, qd.symbols)
    bias = rate.bias
    # The recursive form of a long chain writes its matrices in intermediate symbols.
    definitions, rate_definitions = kin.definitions, (*kin.definitions, *rate.definitions)
    acceleration_entries = tuple(
        sp.Add(bias[row], *(kin.jacobian[row, k] * qdd.symbols[k] for k in range(dof)))
        for row in range(6)
    )
    return (
        Routine(
            name="transforms",
            summary="Every frame H_0^i, i = 1..N, in the base frame (tool applied to the last).",
            arguments=(q,),
            outputs=(
                Output(
                    "T_0_i",
                    (n_rows, 4, 4),
                    tuple(entry for matrix in kin.transforms for entry in matrix),
                    f"homogeneous transforms base ← frame i, lengths in {robot.length_unit}",
                ),
            ),
            definitions=definitions,
        ),
        Routine(
            name="forward",
            summary="Forward kinematics H_0^N: the last frame (the tool, if any) in the base frame.",
            arguments=(q,),
            outputs=(
                Output("T_0_n", (4, 4), tuple(kin.transforms[-1]),
                       f"homogeneous transform base ← last frame, lengths in {robot.length_unit}"),
            ),
            definitions=definitions,
        ),
        Routine(
            name="jacobian",
            summary="Geometric Jacobian, rows [v; ω], base frame, reference point o_n "
            "(origin of the last frame).",
            arguments=(q,),
            outputs=(
                Output("J", (6, dof), jacobian_entries,
                       f"rows [v; ω], v in {robot.length_unit}/s and ω in rad/s per unit "
                       "joint rate"),
            ),
            definitions=definitions,
        ),
        Routine(
            name="twist",
            summary="Twist ξ = J(q) q̇ of the last frame: [v; ω] in the base frame at o_n.",
            arguments=(q, qd),
            outputs=(
                Output("xi", (6,), twist_entries,
                       f"[vx, vy, vz] in {robot.length_unit}/s, then [ωx, ωy, ωz] in rad/s"),
            ),
            definitions=definitions,
        ),
        Routine(
            name="jacobian_dot",
            summary="Rate of the Jacobian J̇ = dJ/dt at (q, q̇), rows [v; ω], base frame, "
            "reference point o_n.",
            arguments=(q, qd),
            outputs=(
                Output("Jd", (6, dof), tuple(rate.matrix),
                       f"rows [v; ω], v in {robot.length_unit}/s and ω in rad/s per unit "
                       "joint rate, per second"),
            ),
            definitions=rate_definitions,
        ),
        Routine(
            name="tool_acceleration",
            summary="Acceleration of the last frame, J(q) q̈ + J̇(q, q̇) q̇: [a; α] in the base "
            "frame at o_n (a the second derivative of o_n, α of the orientation's ω).",
            arguments=(q, qd, qdd),
            outputs=(
                Output("xid", (6,), acceleration_entries,
                       f"[ax, ay, az] in {robot.length_unit}/s², then [αx, αy, αz] in rad/s²"),
            ),
            definitions=rate_definitions,
        ),
    )


def dynamics_routines(dyn: Dynamics) -> tuple[Routine, ...]:
    """The dynamics routines: τ, M, C, g, friction, q̈ (not for a singular mass matrix, see
    ``dyn.no_forward_dynamics``) and the energies (SI outputs)."""
    robot = dyn.kin.robot
    unit = robot.length_unit
    q = Argument("q", dyn.q, f"joint positions, rad (revolute) or {unit} (prismatic)")
    qd = Argument("qd", dyn.qd, f"joint velocities, rad/s or {unit}/s")
    qdd = Argument("qdd", dyn.qdd, f"joint accelerations, rad/s² or {unit}/s²")
    tau = Argument("tau", dyn.tau, "joint torques (N·m) or forces (N)")
    coordinates = "SI coordinates (rad, m)"
    definite = "definite" if dyn.no_forward_dynamics is None else "semidefinite (singular)"

    def routine(name: str, summary: str, arguments: tuple[Argument, ...], output: str,
                quantity: Quantity, description: str) -> Routine:
        return Routine(
            name=name, summary=summary, arguments=arguments,
            outputs=(Output(output, quantity.shape, quantity.entries, description),),
            definitions=quantity.definitions,
        )

    forward = () if dyn.forward_dynamics is None else (
        routine("forward_dynamics", "Forward dynamics: the joint accelerations q̈ that the "
                "torques tau produce.", (q, qd, tau), "qdd", dyn.forward_dynamics,
                f"joint accelerations, rad/s² or {unit}/s²"),
    )
    return (
        routine("inverse_dynamics", "Inverse dynamics τ = M(q) s∘q̈ + C(q, q̇) s∘q̇ + g(q) + "
                "friction(q̇): rigid bodies, motor armature and friction.", (q, qd, qdd), "tau",
                dyn.inverse_dynamics, "joint torques N·m (revolute) and forces N (prismatic)"),
        routine("mass_matrix", "Joint-space mass matrix M(q), motor armature G²·Jm included.",
                (q,), "M", dyn.mass_matrix, f"symmetric positive {definite}, {coordinates}"),
        routine("coriolis", "Coriolis and centrifugal matrix C(q, q̇) from the Christoffel "
                "symbols of M (so Ṁ − 2C is skew-symmetric).", (q, qd), "C", dyn.coriolis,
                f"{coordinates}; multiply by s∘q̇"),
        routine("gravity", "Gravity torques g(q) (the file's [dynamics] gravity, world frame).",
                (q,), "g", dyn.gravity, "N·m (revolute) and N (prismatic)"),
        routine("friction", "The torque friction takes, |G|(B|G| s∘q̇ + Tc(q̇)) per joint "
                "(roboticstoolbox-python's Link.friction with the opposite sign).", (qd,),
                "tau_f", dyn.friction, "N·m (revolute) and N (prismatic)"),
        *forward,
        routine("kinetic_energy", "Kinetic energy ½ (s∘q̇)ᵀ M(q) (s∘q̇), armature included.",
                (q, qd), "E_kin", dyn.kinetic_energy, "J"),
        routine("potential_energy", "Potential energy −Σ m gᵀc of the bodies in the world frame "
                "(zero at the world origin).", (q,), "E_pot", dyn.potential_energy, "J"),
    )


def parametric_routines(kin: Kinematics) -> tuple[Routine, ...]:
    """``<name>_parametric`` for each routine: the robot's parameters as one more input.

    Only for a robot with ``[parameters]`` (empty otherwise). The extra argument ``params``
    holds the parameter values in the robot file's order and units; the ordinary routines
    bake the file's values in. Each parameter is an independent input: one whose default is
    written in terms of another (``l2 = "l1 / 2"``) does not follow it.
    """
    return parametric_twins(kin.robot, kinematics_routines(kin))


def parametric_twins(robot: Robot, routines: tuple[Routine, ...]) -> tuple[Routine, ...]:
    """``<name>_parametric`` of each of ``routines``, or nothing for a robot without parameters."""
    parameters = robot.parameters
    if not parameters:
        return ()
    params = Argument(
        "params",
        tuple(parameter.symbol for parameter in parameters),
        "parameter values (" + ", ".join(parameter.name for parameter in parameters)
        + ") in the robot file's units",
    )
    return tuple(
        dataclasses.replace(routine, name=f"{routine.name}_parametric",
                            summary=f"{routine.summary} Parameters from ``params``.",
                            arguments=(*routine.arguments, params))
        for routine in routines
    )


def prepared_routines(kin: Kinematics, dyn: Dynamics | None = None,
                      ident: Identification | None = None) -> tuple[PreparedRoutine, ...]:
    """Every routine a generated module holds, prepared: kinematics, dynamics (when ``dyn``
    is given), the regressor and base parameters (when ``ident`` is), then the parametric
    twins of all but the base parameters' (whose K is solved at the parameters' defaults).
    """
    ordinary = (*kinematics_routines(kin),
                *((*dynamics_routines(dyn), *derivative_routines(dyn), *friction_routines(dyn))
                  if dyn is not None else ()))
    identifying = identification_routines(ident) if ident is not None else ()
    twins = (*ordinary, *identifying[:1])  # regressor_parametric: Y is exact in the parameters
    try:
        return (
            *(prepare_recorded(routine, kin.parameter_values)
              for routine in (*ordinary, *identifying)),
            *(prepare_recorded(routine, {}) for routine in parametric_twins(kin.robot, twins)),
        )
    except DynamicsError as error:
        raise DynamicsError(f"{kin.robot.source.path}: {error}") from None


def prepare_recorded(routine: Routine,
                     parameter_values: Mapping[sp.Symbol, sp.Expr]) -> PreparedRoutine:
    """:func:`prepare` for the generated modules' routines: a routine written in recorded
    definitions (the dynamics, the regressor, a long chain's kinematics) becomes a
    :class:`~derive.codegen.program.Program` — parameters substituted, constants folded,
    repeated terms shared, without rebuilding SymPy expressions; the rest as :func:`prepare`.
    """
    if not routine.definitions:
        return prepare(routine, parameter_values)
    budget.check(f"preparing {routine.name}")
    try:
        program = program_of(routine.definitions, [output.entries for output in routine.outputs],
                             parameter_values, f"preparing {routine.name}")
    except DivisionByZero:
        raise _division_by_zero(routine.name) from None
    outputs = tuple(dataclasses.replace(output, entries=()) for output in routine.outputs)
    return PreparedRoutine(routine=routine, intermediates=(), outputs=outputs, program=program)


def _division_by_zero(name: str) -> DynamicsError:
    return DynamicsError(
        f"{name}: divides by zero for the robot file's values"
        + (" (the mass matrix is singular: some joint moves no inertia about its axis, "
           "e.g. point masses on the axis of the last joint)"
           if name.startswith("forward_dynamics") else ""))


def prepare(routine: Routine, parameter_values: Mapping[sp.Symbol, sp.Expr]) -> PreparedRoutine:
    """Substitute parameter defaults, evaluate constants to floats and extract common terms
    (SymPy expressions throughout, for printers that work on them: the inverse kinematics')."""
    budget.check(f"preparing {routine.name}")
    if routine.definitions:
        return _prepare_definitions(routine, parameter_values)
    values = dict(parameter_values)
    memo: dict[sp.Expr, tuple[sp.Expr, bool]] = {}
    substituted: dict[sp.Expr, sp.Expr] = {}
    entries = [
        _numeric(substitute(sp.sympify(entry), values, substituted), memo)
        for output in routine.outputs
        for entry in output.entries
    ]
    sizes: dict[sp.Expr, int] = {}
    largest = max((operation_count(entry, sizes) for entry in entries), default=0)
    symbols = _checked_symbols("_t", f"sharing the terms of {routine.name}")
    budget.check(f"sharing the terms of {routine.name}")
    if largest <= CANONICAL_MAX_OPERATIONS:
        intermediates, reduced = _shortest_cse(entries, routine.arguments)
    elif largest <= OPT_CSE_MAX_OPERATIONS:
        intermediates, reduced = sp.cse(entries, symbols=symbols, order="none")
    else:
        # sp.cse first runs opt_cse, whose sign and argument matching walks every tree in
        # full: its time grows with the written-out size. tree_cse alone still shares every
        # repeated subtree (the part that keeps nested products linear), with fewer savings.
        intermediates, reduced = tree_cse(entries, symbols, {}, "none", ())
    outputs = []
    position = 0
    for output in routine.outputs:
        size = len(output.entries)
        outputs.append(
            Output(output.name, output.shape, tuple(reduced[position : position + size]),
                   output.description)
        )
        position += size
    return PreparedRoutine(routine=routine, intermediates=tuple(intermediates), outputs=tuple(outputs))


def _prepare_definitions(
    routine: Routine, parameter_values: Mapping[sp.Symbol, sp.Expr]
) -> PreparedRoutine:
    """:func:`prepare` for a routine written in intermediate definitions (the dynamics, a long
    chain's kinematics).

    Parameters are substituted and constants evaluated definition by definition; a
    definition that becomes a number or a symbol, or that only one later expression uses, is
    written into its user; definitions no output needs are dropped; the rest are numbered
    ``_t0, _t1, …`` in evaluation order. No whole-routine CSE: the recursion already shares
    every vector component, and its definitions are kept in the order it wrote them.
    """
    values: dict[sp.Symbol, sp.Expr] = dict(parameter_values)
    memo: dict[sp.Expr, tuple[sp.Expr, bool]] = {}
    kept: list[tuple[sp.Symbol, sp.Expr]] = []
    for number, (symbol, expression) in enumerate(routine.definitions):
        if number % CHECK_EVERY == 0:
            budget.check(f"preparing {routine.name}")
        value = _numeric(expression.xreplace(values), memo)
        if value.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
            raise _division_by_zero(routine.name)
        if is_trivial(value):
            values[symbol] = value
        else:
            kept.append((symbol, value))
    entries = [_numeric(sp.sympify(entry).xreplace(values), memo)
               for output in routine.outputs for entry in output.entries]
    defined = {symbol for symbol, _ in kept}
    uses: dict[sp.Symbol, int] = dict.fromkeys(defined, 0)
    needed = set().union(*(entry.free_symbols & defined for entry in entries))
    for entry in entries:
        for symbol in entry.free_symbols & defined:
            uses[symbol] += 1
    live = []
    for symbol, expression in reversed(kept):
        if symbol in needed:
            live.append((symbol, expression))
            for used in expression.free_symbols & defined:
                needed.add(used)
                uses[used] += 1
    live.reverse()
    inlined: dict[sp.Symbol, sp.Expr] = {}
    intermediates = []
    names = sp.numbered_symbols("_t", real=True)
    for symbol, expression in live:
        expression = expression.xreplace(inlined)
        if uses[symbol] == 1:
            inlined[symbol] = expression
        else:
            inlined[symbol] = next(names)
            intermediates.append((inlined[symbol], expression))
    reduced = [entry.xreplace(inlined) for entry in entries]
    budget.check(f"sharing the terms of {routine.name}")
    intermediates, reduced = _shared_terms(intermediates, reduced, routine.name)
    outputs = []
    position = 0
    for output in routine.outputs:
        size = len(output.entries)
        outputs.append(Output(output.name, output.shape, tuple(reduced[position:position + size]),
                              output.description))
        position += size
    return PreparedRoutine(routine=routine, intermediates=tuple(intermediates), outputs=tuple(outputs))


def _shared_terms(
    intermediates: list[tuple[sp.Symbol, sp.Expr]], entries: list[sp.Expr], name: str
) -> tuple[list[tuple[sp.Symbol, sp.Expr]], list[sp.Expr]]:
    """CSE across a routine's intermediates and entries (sines and cosines of the joints,
    repeated products of the recursion), merged into one evaluation order numbered
    ``_t0, _t1, …``: each shared term is placed just before its first use."""
    count = len(intermediates)
    replacements, reduced = sp.cse(
        [expression for _, expression in intermediates] + entries,
        symbols=_checked_symbols("_s", f"sharing the terms of {name}"), order="none")
    definitions = dict(replacements)
    aliases: dict[sp.Symbol, sp.Expr] = {}  # intermediates that became one shared term
    for (symbol, _), expression in zip(intermediates, reduced[:count], strict=True):
        if expression.is_Atom:
            aliases[symbol] = expression
        else:
            definitions[symbol] = expression
    definitions = {symbol: expression.xreplace(aliases) for symbol, expression in definitions.items()}
    intermediates = [(symbol, expression) for symbol, expression in intermediates
                     if symbol not in aliases]
    reduced = [*reduced[:count], *(entry.xreplace(aliases) for entry in reduced[count:])]
    order: list[sp.Symbol] = []
    placed: set[sp.Symbol] = set()

    def place(symbol: sp.Symbol) -> None:
        # Shared terms a definition uses come first; definitions are already in order.
        for used in sorted(definitions[symbol].free_symbols, key=sp.default_sort_key):
            if used in definitions and used not in placed and used not in intermediates_set:
                place(used)
        placed.add(symbol)
        order.append(symbol)

    intermediates_set = {symbol for symbol, _ in intermediates}
    for symbol, _ in intermediates:
        place(symbol)
    for entry in reduced[count:]:
        for used in sorted(entry.free_symbols, key=sp.default_sort_key):
            if used in definitions and used not in placed:
                place(used)
    names = dict(zip(order, sp.numbered_symbols("_t", real=True)))
    renamed = [(names[symbol], definitions[symbol].xreplace(names)) for symbol in order]
    return renamed, [entry.xreplace(names) for entry in reduced[count:]]


def _checked_symbols(prefix: str, what: str) -> Iterator[sp.Symbol]:
    """``sp.numbered_symbols(prefix, real=True)`` that checks the derivation budget every
    ``CHECK_EVERY`` symbols: SymPy's ``cse`` takes one per shared term, so a CSE that runs
    past the budget stops inside, near the limit, with the budget's one-line message."""
    for number, symbol in enumerate(sp.numbered_symbols(prefix, real=True)):
        if number % CHECK_EVERY == 0:
            budget.check(what)
        yield symbol


def _shortest_cse(
    entries: list[sp.Expr], arguments: tuple[Argument, ...]
) -> tuple[list[tuple[sp.Symbol, sp.Expr]], list[sp.Expr]]:
    """Canonical CSE of ``entries`` as they are or with every sum collected in the sines and
    cosines of the arguments' symbols (sin q1, cos q1, sin q2, …), whichever has fewer
    operations; the first on a tie.

    Collecting writes ``s1·a − s1·b + c1·d`` as ``s1·(a − b) + c1·d``, which lets CSE share
    ``a − b`` with the entries that hold it alone (the Puma 560's Jacobian: 76 → 65
    operations); where the factored sums share less (the Panda) the entries stay as they are.
    """
    factors = [function(symbol) for argument in arguments for symbol in argument.symbols
               for function in (sp.sin, sp.cos)]
    collected = [_collected(entry, factors) for entry in entries]
    candidates = [sp.cse(candidate, symbols=_checked_symbols("_t", "sharing terms"), order="canonical")
                  for candidate in (entries, collected)]
    return min(candidates, key=_cse_operations)


def _collected(entry: sp.Expr, factors: list[sp.Expr]) -> sp.Expr:
    """A sum's terms grouped by the first of ``factors`` each has as a factor: ``f·(a + b)``.

    One level only (the grouped sums are not collected again), in milliseconds where
    ``sp.collect`` takes seconds on a 7-joint arm's entries.
    """
    if not entry.is_Add:
        return entry
    groups: dict[sp.Expr, list[sp.Expr]] = {}
    rest = []
    for term in entry.args:
        arguments = sp.Mul.make_args(term)
        factor = next((f for f in factors if f in arguments), None)
        if factor is None:
            rest.append(term)
        else:
            groups.setdefault(factor, []).append(
                sp.Mul(*(argument for argument in arguments if argument != factor)))
    return sp.Add(*(factor * sp.Add(*terms) for factor, terms in groups.items()), *rest)


def _cse_operations(result: tuple[list[tuple[sp.Symbol, sp.Expr]], list[sp.Expr]]) -> int:
    intermediates, reduced = result
    return sum(sp.count_ops(expression) for _, expression in intermediates) + sum(
        sp.count_ops(expression) for expression in reduced)


def _numeric(expression: sp.Expr, memo: dict[sp.Expr, tuple[sp.Expr, bool]]) -> sp.Expr:
    """``expression`` with every constant subexpression evaluated to a float (integers kept).

    Like ``evalf``, but each maximal constant subtree becomes one float (``evalf`` would leave
    ``cos(x + pi/7)`` with an exact ``pi/7``, this gives ``cos(x + 0.4487…)``), and each shared
    subtree is converted once: an arm without parallel axes keeps its entries as nested
    products whose trees are exponentially larger than their graphs, and ``evalf`` (like
    ``free_symbols``) would walk every path.
    """
    result, constant = _numeric_node(expression, memo)
    if constant and not expression.is_Integer:
        return expression.evalf(FLOAT_DIGITS)
    return result


def _numeric_node(
    expression: sp.Expr, memo: dict[sp.Expr, tuple[sp.Expr, bool]]
) -> tuple[sp.Expr, bool]:
    """(converted expression, whether it is constant); constants are converted by the caller."""
    if expression in memo:
        return memo[expression]
    if not expression.args:
        entry = (expression, not expression.is_Symbol)
    else:
        converted = [_numeric_node(arg, memo) for arg in expression.args]
        if all(constant for _, constant in converted):
            entry = (expression, True)
        else:
            args = (value if not constant or value.is_Integer else value.evalf(FLOAT_DIGITS)
                    for value, constant in converted)
            entry = (expression.func(*args), False)
    memo[expression] = entry
    return entry
