"""Base parameters: the b = rank Y combinations of π that the dynamics determine.

τ = Y π has columns that vanish identically (a parameter τ never sees, such as the first
body's mass) or that are fixed linear combinations of other columns (a body's mass acts on
the joints below it like inertia of its parent: Khalil & Gautier's regrouping). The base
parameters β = K π (b×P) keep one column per independent direction, so that

    Y_b(q, q̇, q̈) K π = Y(q, q̇, q̈) π   for every π, q, q̇, q̈,

with Y_b (DOF×b) of full column rank: Y_b is Y's columns at the b kept parameters, and K
holds 1 at each kept parameter and, at every other parameter, the coefficients expressing
its column in the kept ones (zero for a column that vanishes).

Which columns are kept (:func:`derive_base_parameters`):

1. Y is evaluated at random states and the columns, each scaled to unit norm, are taken in
   a fixed order of preference; a column is kept when it is not in the span of those kept
   before it (Gram–Schmidt, relative tolerance ``INDEPENDENCE_TOLERANCE``): b is the rank.
   The order puts last what Khalil & Gautier's rules regroup, so that the kept parameters
   carry their names: per revolute joint with axis u in frame i the mass, the first-moment
   component along u's largest component and the inertia diagonal entry they subtract
   (YY for an axis along z, giving XXR = XX − YY; XX for y; ZZ for x); per prismatic joint
   the six inertia entries; and the motor inertia Ia (absorbed by the first joint's ZZ).
2. The coefficients of each dropped column are solved exactly where the geometry is exact
   (rational lengths, angles whose sines and cosines are rational, ``[parameters]`` as
   symbols): Y is evaluated at rational states (each revolute angle through its rational
   cosine and sine (1 − t²)/(1 + t²), 2t/(1 + t²)) in exact arithmetic, the relations are
   solved over the rationals (or the field of rational functions of the parameters) and
   checked on every other sample exactly. Geometry with floating-point constants (an
   ``rpy`` of 0.4 rad, an angle of π/18) gets least-squares coefficients instead, as
   ``sympy.Float`` (``exact`` is then False) and ``[parameters]`` at their defaults.

A base parameter is named after its kept standard parameter, with ``R`` appended when it
regroups others (``ZZ1R = ZZ1 + Ia1 + …``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp
from sympy.polys.matrices import DomainMatrix

from derive.model.robot import JointType
from derive.symbolic.dynamics import DynamicsError, Quantity
from derive.symbolic.kinematics import joint_axes_in_child_frames
from derive.symbolic.regressor import (
    BODY_PARAMETERS,
    DRIVE_PARAMETERS,
    Regressor,
)

INDEPENDENCE_TOLERANCE = 1e-7  # residual norm of a unit column against the kept ones
ZERO_COLUMN_TOLERANCE = 1e-10  # column norm, relative to the largest column's
NUMERIC_SAMPLES_PER_PARAMETER = 3  # rows of the numeric sample matrix per column of Y
EXACT_EXTRA_SAMPLES = 3  # exact states beyond the ⌈b / DOF⌉ needed to fix the relations
REST_PERIOD = 4  # every joint is at rest (q̇ = 0) in one sample out of this many


@dataclass(frozen=True)
class BaseParameters:
    """β = K π and the base regressor Y_b (full column rank) with Y_b β = Y π.

    Attributes:
        names: b identifiers, the kept standard parameter's name with ``R`` appended when
            it regroups others (``ZZ1R``), in π's order.
        symbols: b SymPy symbols of those names (no assumptions).
        kept: b positions in π of the kept parameters: Y_b = Y[:, kept].
        map: K, b×P SymPy matrix (exact numbers, ``[parameters]`` symbols where the
            geometry has them; ``sympy.Float`` when not ``exact``).
        expressions: b expressions K π in π's symbols, e.g. ``ZZ1 + Ia1 + 0.186…*m2``.
        values: b values K π_file (SI), ``[parameters]`` symbols where π has them.
        regressor: Y_b as a Quantity of shape (DOF, b) (the regressor's inputs, only the
            definitions its entries need).
        exact: True when K was solved in exact arithmetic.
    """

    names: tuple[str, ...]
    symbols: tuple[sp.Symbol, ...]
    kept: tuple[int, ...]
    map: sp.Matrix
    expressions: tuple[sp.Expr, ...]
    values: tuple[sp.Expr, ...]
    regressor: Quantity
    exact: bool


def derive_base_parameters(reg: Regressor, *, seed: int = 0,
                           fixed_parameters: bool = False) -> BaseParameters:
    """The base parameters of ``reg`` (see the module docstring); ``seed`` fixes the samples.

    ``fixed_parameters``: solve K with the robot's ``[parameters]`` at their (rational)
    defaults instead of as symbols, so that K holds numbers only (what a generated module
    bakes in). The exact solve over the rational functions of many parameters grows fast
    (the Puma's five ``--parametric`` lengths: more than five minutes); at the defaults it
    takes as long as for a robot without parameters.

    Raises:
        DynamicsError: an exact relation found at some states fails at others (cannot
            happen for a correct regressor; a safeguard).
    """
    rng = np.random.default_rng(seed)
    dof, size = reg.matrix.shape
    evaluator = _Evaluator(reg)
    count = max(10, math.ceil(NUMERIC_SAMPLES_PER_PARAMETER * size / dof))
    numeric = np.vstack([evaluator.numeric(*state) for state in _random_states(reg, rng, count)])
    kept = sorted(_independent_columns(numeric, preference_order(reg)))
    dropped = [column for column in range(size) if column not in kept]
    coefficients = _exact_coefficients(reg, evaluator, kept, dropped, rng, fixed_parameters)
    exact = coefficients is not None
    if coefficients is None:
        solution = np.linalg.lstsq(numeric[:, kept], numeric[:, dropped], rcond=None)[0]
        coefficients = sp.Matrix(len(kept), len(dropped),
                                 lambda i, j: sp.Float(solution[i, j], 17) if abs(solution[i, j]) > 1e-13 else 0)
    mapping = sp.zeros(len(kept), size)
    for i, column in enumerate(kept):
        mapping[i, column] = 1
    for j, column in enumerate(dropped):
        mapping[:, column] = coefficients[:, j]
    names = tuple(reg.parameters.names[column] + ("R" if any(mapping[i, c] != 0 for c in dropped) else "")
                  for i, column in enumerate(kept))
    pi = reg.parameters.vector
    expressions = tuple(sp.expand(entry) for entry in mapping * pi)
    values = tuple(sp.expand(entry) for entry in mapping * reg.parameters.value_vector)
    return BaseParameters(
        names=names, symbols=tuple(sp.Symbol(name) for name in names), kept=tuple(kept),
        map=mapping, expressions=expressions, values=values,
        regressor=_columns(reg.matrix, kept), exact=exact,
    )


def expressions_in_lengths(base: BaseParameters, reg: Regressor,
                           lengths: Mapping[sp.Symbol, sp.Expr], *,
                           seed: int = 0) -> tuple[sp.Expr, ...] | None:
    """``base.expressions`` (β = K π) with K's coefficients as polynomials in the DH lengths
    (Khalil & Gautier's ``m_3 a_2²``, ``mz_3 d_3``) and the robot's ``[parameters]`` where they
    are numbers in ``base``, or None when that cannot be shown exactly (inexact geometry, a
    relation that is not polynomial) or there are no such symbols.

    ``reg`` is the regressor of the same robot derived with its constant DH lengths as the
    symbols ``lengths`` (symbol → value); ``base`` was found on the numeric one. Per dropped
    column c and the kept columns S its relation holds at the file's values (K's non-zero
    entries), Y[:, c] = Y[:, S] x is solved over the polynomials in the lengths at exact
    rational states and checked exactly on further states; x at the lengths' values must be
    K's numbers. A relation that holds only where lengths coincide (the Panda's a_4 = −a_3)
    is solved again with each length equal to ± an earlier one of the same magnitude.
    """
    evaluator = _Evaluator(reg, lengths)
    if not evaluator.exact or not base.exact or not evaluator.parameters:
        return None
    ring, *generators = sp.ring(evaluator.parameters, sp.QQ)
    domain = ring.to_domain()
    values = {symbol: sp.sympify(value) for symbol, value in zip(evaluator.parameters, (
        *(p.value for p in reg.kin.robot.parameters), *lengths.values()), strict=True)}
    defaults = [sp.QQ(int(value.p), int(value.q)) for value in values.values()]
    dof, size = reg.matrix.shape
    kept = list(base.kept)
    dropped = [c for c in range(size) if c not in kept and any(base.map[:, c])]
    supports = {c: [i for i in range(len(kept)) if base.map[i, c] != 0] for c in dropped}
    samples = math.ceil(max((len(s) for s in supports.values()), default=0) / dof)
    samples += EXACT_EXTRA_SAMPLES

    def sampled(inputs: Sequence[object]) -> list[list[object]] | None:
        """Y's rows at ``samples`` exact states, the parameters and lengths as ``inputs``."""
        rng = np.random.default_rng(seed)
        rows: list[list[object]] = []
        for index in range(samples):
            sample = evaluator.exact_sample(rng, inputs, index)
            if sample is None:
                return None
            rows.extend([domain.convert(sp.QQ(v.numerator, v.denominator)
                                        if isinstance(v, (int, Fraction)) else v)
                         for v in sample[row * size:(row + 1) * size]] for row in range(dof))
        return rows

    def relation(rows: list[list[object]], column: int) -> list[sp.Expr] | None:
        """x with Y[:, column] = Y[:, S] x on ``rows`` exactly, or None."""
        support = [kept[i] for i in supports[column]]
        floats = np.array([[float(rows[r][c](*defaults)) for c in support]
                           for r in range(len(rows))])
        chosen = _independent_columns(floats.T, range(len(rows)))
        if len(chosen) < len(support):
            return None
        others = [row for row in range(len(rows)) if row not in chosen]

        def block(selected: Sequence[int], columns: Sequence[int]) -> DomainMatrix:
            return _block(rows, selected, columns, domain)

        numerator, denominator = block(chosen, support).solve_den(block(chosen, [column]))
        if others and block(others, support) * numerator != block(others, [column]) * denominator:
            return None
        solution = [sp.cancel(value / domain.to_sympy(denominator))
                    for value in numerator.to_Matrix()]
        if not all(x.is_polynomial(*evaluator.parameters)
                   and x.xreplace(values) == base.map[i, column]
                   for i, x in zip(supports[column], solution, strict=True)):
            return None
        return solution

    generic = sampled(generators)
    coincident: list[list[object]] | None = None
    mapping = base.map.copy()
    for column in dropped:
        solution = relation(generic, column) if generic is not None else None
        if solution is None:
            if coincident is None:
                coincident = sampled(_coincident(generators, [*values.values()],
                                                 len(reg.kin.robot.parameters))) or []
            solution = relation(coincident, column) if coincident else None
        if solution is None:
            return None
        for i, x in zip(supports[column], solution, strict=True):
            mapping[i, column] = x
    return tuple(sp.expand(entry) for entry in mapping * reg.parameters.vector)


def _coincident(generators: Sequence[object], values: Sequence[sp.Expr],
                first: int) -> list[object]:
    """``generators`` with each from position ``first`` on (a length) replaced by ± an
    earlier length's generator whose value has the same magnitude (sign of their ratio)."""
    inputs = list(generators)
    for j in range(first, len(values)):
        for i in range(first, j):
            if values[i] != 0 and abs(values[j]) == abs(values[i]) and inputs[i] is generators[i]:
                inputs[j] = generators[i] * int(sp.sign(values[j] / values[i]))
                break
    return inputs


def preference_order(reg: Regressor) -> list[int]:
    """Positions of π in the order columns are offered to be kept: first what Khalil &
    Gautier's rules keep, body by body from the base (inertia, then first moment, then
    mass), then fv, fcp, fcn; last what they regroup (see the module docstring)."""
    robot = reg.kin.robot
    dof = robot.dof
    regrouped: list[int] = []
    for k, (joint, (axis, _)) in enumerate(zip(robot.moving_joints, joint_axes_in_child_frames(reg.kin),
                                               strict=True)):
        first = len(BODY_PARAMETERS) * k
        if joint.type is JointType.PRISMATIC:
            names: tuple[str, ...] = ("XX", "XY", "YY", "XZ", "YZ", "ZZ")
        else:
            magnitudes = [abs(float(sp.sympify(c).xreplace(reg.kin.parameter_values))) for c in axis]
            along = int(np.argmax(magnitudes))
            names = ("m", ("mx", "my", "mz")[along], ("XX", "YY", "ZZ")[(along + 2) % 3])
        regrouped.extend(first + BODY_PARAMETERS.index(name) for name in names)
    drives = len(BODY_PARAMETERS) * dof
    regrouped.extend(drives + len(DRIVE_PARAMETERS) * k for k in range(dof))  # Ia
    body_order = [4, 5, 6, 7, 8, 9, 1, 2, 3, 0]  # XX … ZZ, mx, my, mz, m
    columns = [len(BODY_PARAMETERS) * k + i for k in range(dof) for i in body_order]
    columns += range(drives, reg.matrix.shape[1])
    return [c for c in columns if c not in regrouped] + regrouped


def _random_states(reg: Regressor, rng: np.random.Generator, count: int) -> list[tuple[np.ndarray, ...]]:
    """``count`` random (q, q̇, q̈), file units: revolute angles uniform in ±π, prismatic
    positions ±1 length unit, rates ±1 SI unit (per s, per s²), each joint at rest
    (q̇ = 0) as :func:`_resting` says."""
    scale = np.array([float(s) for s in reg.si_scale])
    prismatic = np.array([joint.type is JointType.PRISMATIC for joint in reg.kin.robot.moving_joints])
    dof = len(reg.q)
    states = []
    for index in range(count):
        q = np.where(prismatic, rng.uniform(-1, 1, dof), rng.uniform(-np.pi, np.pi, dof))
        qd, qdd = rng.uniform(-1, 1, (2, dof)) / scale
        qd[_resting(index, dof)] = 0.0
        states.append((q, qd, qdd))
    return states


def _resting(index: int, dof: int) -> list[int]:
    """The joints at rest (q̇ = 0) in sample ``index``: each in every ``REST_PERIOD``-th
    sample, so that the Coulomb columns (zero at rest) differ from constant ones (a
    vertical prismatic joint's gravity load) on the samples."""
    return [k for k in range(dof) if (index + k) % REST_PERIOD == 0]


def _independent_columns(samples: np.ndarray, order: Sequence[int]) -> list[int]:
    """Columns of ``samples`` kept in ``order`` when not in the span of those kept before
    (two passes of Gram–Schmidt on unit columns)."""
    norms = np.linalg.norm(samples, axis=0)
    largest = norms.max()
    basis: list[np.ndarray] = []
    kept = []
    for column in order:
        if norms[column] <= ZERO_COLUMN_TOLERANCE * largest:
            continue
        vector = samples[:, column] / norms[column]
        for _ in range(2):
            for direction in basis:
                vector = vector - (direction @ vector) * direction
        residual = np.linalg.norm(vector)
        if residual > INDEPENDENCE_TOLERANCE:
            basis.append(vector / residual)
            kept.append(column)
    return kept


class _Evaluator:
    """Y compiled to Python code over any number type: floats for the numeric samples,
    ``Fraction`` for exact ones, polynomials of QQ[parameters] for exact ones of a robot
    whose geometry has ``[parameters]``.

    The code's inputs are the robot's parameters (then ``lengths``' symbols: the DH lengths
    of a regressor derived with them as symbols, at their values), the constants of Y other
    than integers (each maximal numeric subexpression: a rational, a float, a radical), its
    trigonometric atoms (sin or cos of expressions in the joint angles), the joint positions
    and the rates q̇, q̈; it returns Y's P·DOF entries row-major. ``exact`` is False when a
    constant is not rational or a revolute angle appears outside sin and cos: then no
    exact sample exists.
    """

    def __init__(self, reg: Regressor,
                 lengths: Mapping[sp.Symbol, sp.Expr] | None = None) -> None:
        self.reg = reg
        lengths = dict(lengths or {})
        self.parameters = [*(parameter.symbol for parameter in reg.kin.robot.parameters), *lengths]
        self.defaults = [*(float(parameter.value) for parameter in reg.kin.robot.parameters),
                         *(float(value) for value in lengths.values())]
        constants: dict[sp.Expr, sp.Symbol] = {}
        atoms: dict[sp.Expr, sp.Symbol] = {}
        memo: dict[sp.Expr, sp.Expr] = {}

        def rewritten(node: sp.Expr) -> sp.Expr:
            if node in memo:
                return memo[node]
            if node.is_number and not node.is_Integer:
                result = constants.setdefault(node, sp.Symbol(f"_c{len(constants)}"))
            elif isinstance(node, (sp.sin, sp.cos)):
                result = atoms.setdefault(node, sp.Symbol(f"_s{len(atoms)}"))
            elif node.is_Atom:
                result = node
            else:
                result = node.func(*(rewritten(argument) for argument in node.args))
            memo[node] = result
            return result

        lines = []
        free: set[sp.Symbol] = set()
        for symbol, expression in reg.matrix.definitions:
            code = rewritten(sp.sympify(expression))
            free |= code.free_symbols
            lines.append(f"    {symbol.name} = {sp.sstr(code)}")
        entries = ", ".join(sp.sstr(rewritten(sp.sympify(entry))) for entry in reg.matrix.entries)
        self.constants, self.atoms = list(constants), list(atoms)
        inputs = [*self.parameters, *constants.values(), *atoms.values(), *reg.q, *reg.qd, *reg.qdd]
        source = "def regressor({}):\n{}\n    return [{}]\n".format(
            ", ".join(symbol.name for symbol in inputs), "\n".join(lines), entries)
        namespace: dict[str, object] = {"sign": _sign}
        exec(compile(source, "<regressor>", "exec"), namespace)  # noqa: S102 - our own printed code
        self.function = namespace["regressor"]
        revolute = {q for q, joint in zip(reg.q, reg.kin.robot.moving_joints, strict=True)
                    if joint.type is JointType.REVOLUTE}
        outside = free & revolute
        self.exact = (all(constant.is_Rational for constant in constants) and not outside
                      and all(p.value.is_Rational for p in reg.kin.robot.parameters)
                      and all(sp.sympify(value).is_Rational for value in lengths.values()))
        self.trigonometric = sp.lambdify([*self.parameters, *reg.q], self.atoms, modules="math")

    def numeric(self, q: Sequence[float], qd: Sequence[float], qdd: Sequence[float]) -> np.ndarray:
        """Y (DOF, P) in floats at a state in the file's units, parameters at their defaults."""
        constants = [float(constant.xreplace(self.reg.kin.parameter_values)) for constant in self.constants]
        atoms = self.trigonometric(*self.defaults, *q) if self.atoms else []
        values = self.function(*self.defaults, *constants, *atoms,
                               *(float(x) for x in (*q, *qd, *qdd)))
        return np.array(values, dtype=float).reshape(self.reg.matrix.shape)

    def exact_sample(self, rng: np.random.Generator, generators: Sequence[object],
                     index: int) -> list[object] | None:
        """Y's entries at random rational state number ``index`` in exact arithmetic (the
        joints :func:`_resting` at rest), the parameters given as ``generators`` (polynomial
        ring elements), or None when a trigonometric atom is not rational there (e.g.
        cos(q + 1/10))."""
        def rational(low: int, high: int) -> Fraction:
            return Fraction(int(rng.integers(low, high)), int(rng.integers(1, 7)))

        angles: dict[sp.Symbol, tuple[sp.Expr, sp.Expr]] = {}
        q: list[Fraction] = []
        for symbol, joint in zip(self.reg.q, self.reg.kin.robot.moving_joints, strict=True):
            t = rational(-6, 7)
            q.append(t)
            if joint.type is JointType.REVOLUTE:  # (cos q, sin q) on the rational unit circle
                t = sp.Rational(t.numerator, t.denominator)
                angles[symbol] = ((1 - t**2) / (1 + t**2), 2 * t / (1 + t**2))
        atoms = []
        for atom in self.atoms:
            value = _trigonometric_value(atom, angles)
            if value is None or not value.is_Rational:
                return None
            atoms.append(Fraction(int(value.p), int(value.q)))
        constants = [Fraction(int(c.p), int(c.q)) for c in self.constants]
        dof = len(self.reg.q)
        rates = [rational(1, 7) * (1 if rng.random() < 0.5 else -1) for _ in range(2 * dof)]
        for k in _resting(index, dof):
            rates[k] = Fraction(0)
        return self.function(*generators, *constants, *atoms, *q, *rates)


def _sign(value: object) -> object:
    """sign of a float or a Fraction (the Coulomb columns' σ)."""
    return int(value > 0) - int(value < 0)


def _exact_coefficients(reg: Regressor, evaluator: _Evaluator, kept: Sequence[int],
                        dropped: Sequence[int], rng: np.random.Generator,
                        fixed_parameters: bool = False) -> sp.Matrix | None:
    """X (len(kept)×len(dropped)) with Y[:, dropped] = Y[:, kept] X, solved in exact
    arithmetic (over the rationals, or the rational functions of the parameters), or None
    when Y has no exact samples (see :class:`_Evaluator`)."""
    if not evaluator.exact:
        return None
    dof, size = reg.matrix.shape
    symbolic = bool(evaluator.parameters) and not fixed_parameters
    if symbolic:
        ring, *generators = sp.ring(evaluator.parameters, sp.QQ)
        domain = ring.to_domain()
    else:  # no parameters, or each at its rational default
        generators = [Fraction(int(p.value.p), int(p.value.q)) for p in reg.kin.robot.parameters]
        domain = sp.QQ
    rows: list[list[object]] = []
    for index in range(math.ceil(len(kept) / dof) + EXACT_EXTRA_SAMPLES):
        sample = evaluator.exact_sample(rng, generators, index)
        if sample is None:
            return None
        rows.extend(sample[row * size:(row + 1) * size] for row in range(dof))
    def element(value: object) -> object:
        if isinstance(value, (int, Fraction)):
            value = sp.QQ(value.numerator, value.denominator)
        return domain.convert(value)

    exact = [[element(value) for value in row] for row in rows]
    nonzero = [column for column in dropped if any(row[column] for row in exact)]
    solution = sp.zeros(len(kept), len(dropped))
    if nonzero:
        defaults = [sp.QQ(int(p.value.p), int(p.value.q)) for p in reg.kin.robot.parameters]
        floats = np.array([[_float(value, defaults) for value in row] for row in rows])
        chosen = _independent_columns(floats[:, kept].T, range(len(rows)))
        if len(chosen) < len(kept):
            return None
        others = [row for row in range(len(rows)) if row not in chosen]

        def block(selected: Sequence[int], columns: Sequence[int]) -> DomainMatrix:
            return _block(exact, selected, columns, domain)

        # fraction-free (Bareiss) over QQ or QQ[parameters]: X = numerator / denominator
        numerator, denominator = _solved(block(chosen, kept), block(chosen, nonzero))
        if others and block(others, kept) * numerator != block(others, nonzero) * denominator:
            raise DynamicsError(
                f"{reg.kin.robot.source.path}: the regressor's column relations found at some "
                "states fail at others (a regressor bug)")
        solved = numerator.to_Matrix() / domain.to_sympy(denominator)
        for j, column in enumerate(nonzero):
            solution[:, dropped.index(column)] = (solved[:, j].applyfunc(sp.factor)
                                                  if symbolic else solved[:, j])
    return solution


def _solved(a: DomainMatrix, b: DomainMatrix) -> tuple[DomainMatrix, object]:
    """(N, d) with a N = d b, by ``solve_den``; over QQ each row of [a | b] is first scaled to
    integers (the solution is the same) and the elimination runs over ZZ, which spares
    the gcd of every rational operation (the Panda's solve: 3.4 s → 2.0 s)."""
    if a.domain != sp.QQ:
        return a.solve_den(b)
    _, joined = a.hstack(b).clear_denoms_rowwise(convert=True)
    columns = a.shape[1]
    numerator, denominator = joined[:, :columns].solve_den(joined[:, columns:])
    return numerator.convert_to(sp.QQ), sp.QQ.convert(denominator, sp.ZZ)


def _trigonometric_value(function: sp.Expr, unit: dict[sp.Symbol, tuple[sp.Expr, sp.Expr]]) -> sp.Expr | None:
    """sin or cos of Σ n_k q_k + c at the angles whose (cos, sin) ``unit`` gives (exact),
    or None when the argument is not of that form (a parameter in it, a non-integer n_k)."""
    argument = function.args[0]
    rotation: sp.Expr = sp.Integer(1)
    rest = argument
    for q, (cosine, sine) in unit.items():
        n = argument.coeff(q)
        if n == 0:
            continue
        if not n.is_Integer:
            return None
        rotation *= (cosine + sp.I * sine) ** int(n)
        rest -= n * q
    if rest.free_symbols:
        return None
    rotation = sp.expand(rotation * (sp.cos(rest) + sp.I * sp.sin(rest)))
    real, imaginary = rotation.as_real_imag()
    return sp.expand(real if isinstance(function, sp.cos) else imaginary)


def _float(value: object, defaults: Sequence[object]) -> float:
    """A sample entry as a float, the parameters at their (rational) defaults."""
    if isinstance(value, (int, Fraction)):
        return float(value)
    return float(value(*defaults)) if defaults else float(value)


def _columns(quantity: Quantity, columns: Sequence[int]) -> Quantity:
    """The quantity's (DOF, P) entries at ``columns``, with only the definitions they need."""
    dof, size = quantity.shape
    entries = tuple(quantity.entries[row * size + column] for row in range(dof) for column in columns)
    needed = set().union(*(sp.sympify(entry).free_symbols for entry in entries))
    definitions = []
    for symbol, expression in reversed(quantity.definitions):
        if symbol in needed:
            definitions.append((symbol, expression))
            needed |= expression.free_symbols
    return Quantity(shape=(dof, len(columns)), entries=entries, definitions=tuple(reversed(definitions)))


def _block(rows: Sequence[Sequence[object]], selected: Sequence[int], columns: Sequence[int],
           domain: object) -> DomainMatrix:
    """The sub-matrix of ``rows`` (domain elements) at rows ``selected`` and ``columns``."""
    return DomainMatrix([[rows[r][c] for c in columns] for r in selected],
                        (len(selected), len(columns)), domain)
