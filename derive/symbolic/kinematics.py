"""SymPy derivation: link transforms A_i, frames H_0^i and the 6×DOF geometric Jacobian.

Conventions (Spong, *Robot Modeling and Control*, ch. 3–4):
- standard DH: A_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i); joint i moves about/along z_{i-1};
- modified DH (Craig): A_i = Rx(α_{i-1}) Tx(a_{i-1}) Rz(θ_i) Tz(d_i), with row i holding
  a_{i-1} and α_{i-1}; joint i moves about/along z_i, the axis of its own frame.
H_0^i = base · A_1 ⋯ A_i, with the tool transform applied after the last row. The Jacobian
is expressed in the base frame at the origin o_n of the last frame (the tool point when a
tool is given), rows [v; ω]: a revolute column is [z × (o_n − o); z], a prismatic column
is [z; 0], with z and o the joint's axis and frame origin.

Expressions are tidied link by link: each H_0^i entry is expanded and products of sines and
cosines are folded into sines and cosines of angle sums (SymPy's ``TR10i``), so a SCARA's
H_0^2 reads cos(φ + θ), not cos φ cos θ − sin φ sin θ; the folded form is kept only where it
has no more operations than the product it came from (where no axes are parallel, nothing
folds and the product is shorter). The Jacobian's cross products also fold sin²x + cos²x.
Every step is bounded so that long chains stay fast (see :func:`_tidy_entry`): no
whole-matrix ``simplify``.

Where no axes are parallel the closed forms grow exponentially along the chain (H_0^i's
entries about ×2.6 per joint). A chain with a frame or Jacobian entry of more than
``RECURSIVE_MIN_OPERATIONS`` written-out operations gets the recursive form instead
(:func:`_recursive_chain`): H_0^i = H_0^{i-1} A_i with H_0^i's entries named as
intermediate symbols (``Kinematics.definitions``), so the derivation and the generated code
are linear in the number of joints; shorter chains keep exactly their closed forms. The
derivation runs inside a :mod:`derive.symbolic.budget`: an entry or definition of more than
``budget.MAX_OPERATIONS`` written-out operations, or more than ``budget.MAX_SECONDS`` of
wall time, stops it with a :class:`derive.symbolic.budget.BudgetError`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import sympy as sp
from sympy.simplify.fu import TR10i

from derive.model.robot import Convention, Joint, JointType, Placement, Robot
from derive.symbolic import budget

FLOAT_DIGITS = 17  # enough for every double to round-trip
TIDY_MAX_TERMS = 24  # sums longer than this are not folded (see _tidy_entry)
EXPAND_MAX_TERMS = 256  # entries whose expansion may exceed this many terms are not expanded
# Angle sums of more terms than this are hidden from TR10i while it folds (see _fold).
FOLD_HIDDEN_ANGLE_TERMS = 8
# A chain with a frame or Jacobian entry of more operations than this, written out, gets the
# recursive form (see _recursive_chain): named from its first frame with entries of more
# than RECURSIVE_FRAME_OPERATIONS.
RECURSIVE_MIN_OPERATIONS = 10_000
RECURSIVE_FRAME_OPERATIONS = 400


@dataclass(frozen=True)
class Kinematics:
    """Closed-form kinematics of a robot; matrices are SymPy, in the joint symbols ``q``.

    Attributes:
        robot: the validated robot these results belong to.
        q: one real symbol per moving joint, in table order.
        link_transforms: A_1 … A_N, one 4×4 per table row (frame i-1 → frame i).
        frames: H_0^0 … H_0^N without the tool (H_0^0 is the base transform), 4×4 each.
        transforms: H_0^1 … H_0^N, one 4×4 per table row, the tool applied to the last.
        joint_axes: per moving joint, (z, o): its axis direction and a point on it, base frame.
        jacobian: 6×DOF, rows [v; ω], base frame, reference point o_n = origin of the last
            transform; units: length unit per rad (or 1 for prismatic columns).
        definitions: the intermediate symbols of the recursive form, (symbol, expression in
            ``q`` and earlier symbols) in evaluation order; the matrices above are written
            in them. Empty for the closed form, where every entry is an expression in ``q``.
    """

    robot: Robot
    q: tuple[sp.Symbol, ...]
    link_transforms: tuple[sp.Matrix, ...]
    frames: tuple[sp.Matrix, ...]
    transforms: tuple[sp.Matrix, ...]
    joint_axes: tuple[tuple[sp.Matrix, sp.Matrix], ...]
    jacobian: sp.Matrix
    definitions: tuple[tuple[sp.Symbol, sp.Expr], ...] = ()

    @property
    def parameter_values(self) -> dict[sp.Symbol, sp.Expr]:
        """Default value of every parameter symbol, as written in the robot file."""
        return {parameter.symbol: parameter.value for parameter in self.robot.parameters}


def derive_kinematics(robot: Robot) -> Kinematics:
    """Derive A_i, H_0^i and J for ``robot``; see the module docstring for conventions.

    Example:
        >>> from derive.model.robot import load_robot
        >>> kin = derive_kinematics(load_robot("denso_hsr"))
        >>> kin.transforms[1][0, 0]
        cos(phi + theta)

    Raises:
        derive.symbolic.budget.BudgetError: the chain needs more operations or time than the budget.
    """
    with budget.derivation(robot):
        return _derived_kinematics(robot)


def link_kinematics(robot: Robot) -> Kinematics:
    """Only ``q`` and the link transforms A_i of ``robot``, the chain not derived: frames,
    transforms, axes and Jacobian are left empty. For checks that need no more
    (:func:`joint_axes_in_child_frames`, :mod:`derive.symbolic.inertia_check`)."""
    symbols = {joint.name: sp.Symbol(joint.name, real=True) for joint in robot.moving_joints}
    return Kinematics(
        robot=robot, q=tuple(symbols[joint.name] for joint in robot.moving_joints),
        link_transforms=tuple(_link_transform(joint, symbols, robot.convention) for joint in robot.joints),
        frames=(), transforms=(), joint_axes=(), jacobian=sp.zeros(6, robot.dof),
    )


def _derived_kinematics(robot: Robot) -> Kinematics:
    symbols = {joint.name: sp.Symbol(joint.name, real=True) for joint in robot.moving_joints}
    link_transforms = tuple(_link_transform(joint, symbols, robot.convention) for joint in robot.joints)
    # The chain is simplified in base-frame-free coordinates (base = identity): the constant
    # base transform creates no angle sums, so it is applied once at the end, untidied.
    closed_frames = _closed_frames(link_transforms, stop_above=RECURSIVE_MIN_OPERATIONS)
    complete = (len(closed_frames) > len(link_transforms)
                and _largest(closed_frames[-1]) <= RECURSIVE_MIN_OPERATIONS)
    chain = _closed_chain(robot, closed_frames) if complete else None
    if chain is None:
        chain = _recursive_chain(robot, link_transforms, closed_frames)
    local_frames, local_last, local_axes, local_jacobian, definitions = chain

    base = placement_matrix(robot.base)

    def in_base(matrix: sp.Matrix) -> sp.Matrix:
        return matrix if robot.base is None else matrix_product(base, matrix)

    frames = tuple(in_base(frame) for frame in local_frames)
    transforms = [in_base(frame) for frame in local_frames[1:]]
    transforms[-1] = in_base(local_last)
    rotation = base[:3, :3]
    joint_axes = tuple(
        (axis, origin) if robot.base is None
        else (matrix_product(rotation, axis), matrix_product(rotation, origin) + base[:3, 3])
        for axis, origin in local_axes
    )
    jacobian = local_jacobian
    if robot.base is not None:
        budget.check("the base transform")
        jacobian = sp.Matrix.vstack(matrix_product(rotation, local_jacobian[:3, :]),
                                    matrix_product(rotation, local_jacobian[3:, :]))
        _check_size(jacobian, "the Jacobian in the base frame")
    return Kinematics(
        robot=robot,
        q=tuple(symbols[joint.name] for joint in robot.moving_joints),
        link_transforms=link_transforms,
        frames=frames,
        transforms=tuple(transforms),
        joint_axes=joint_axes,
        jacobian=jacobian,
        definitions=tuple(definitions),
    )


# The chain in base-frame-free coordinates: frames H^0 … H^N (H^0 = identity), the last
# frame with the tool, per moving joint (axis, point), the Jacobian, and the definitions of
# the intermediate symbols the recursive form writes them in (none for the closed form).
_Chain = tuple[list[sp.Matrix], sp.Matrix, list[tuple[sp.Matrix, sp.Matrix]], sp.Matrix,
               list[tuple[sp.Symbol, sp.Expr]]]


def _closed_chain(robot: Robot, frames: list[sp.Matrix]) -> _Chain | None:
    """The chain in closed form from all its closed ``frames``, or None when a Jacobian entry
    has more than ``RECURSIVE_MIN_OPERATIONS`` operations written out."""
    last = frames[-1]
    if robot.tool is not None:
        last = _tidy(matrix_product(last, placement_matrix(robot.tool)))
        _check_size(last, "the tool frame")
    axes = _local_axes(robot, frames)
    jacobian = _jacobian(robot, axes, last[:3, 3])
    if _largest(jacobian) > RECURSIVE_MIN_OPERATIONS:
        return None
    return frames, last, axes, jacobian, []


def _closed_frames(links: tuple[sp.Matrix, ...], stop_above: int) -> list[sp.Matrix]:
    """H^0 = 1, H^1, … multiplied and tidied link by link, up to the first frame with an
    entry of more than ``stop_above`` operations written out (it is the last one returned)."""
    frames = [sp.eye(4)]
    for link in links:
        budget.check(f"H_0^{len(frames)}")
        frames.append(_tidy(matrix_product(frames[-1], link)))
        _check_size(frames[-1], f"H_0^{len(frames) - 1}")
        if _largest(frames[-1]) > stop_above:
            break
    return frames


def _recursive_chain(robot: Robot, links: tuple[sp.Matrix, ...], closed: list[sp.Matrix]) -> _Chain:
    """The recursive form of a chain too long for closed forms: H^i = H^{i-1} A_i with the
    entries of H^i named (``_H<i>_<row><column>``, the tool frame ``_Ht_…``) from the first
    frame whose closed-form entries exceed ``RECURSIVE_FRAME_OPERATIONS`` operations (at the
    latest from the last frame), so every later frame, the tool point o_n and hence every
    Jacobian column are a few operations in the previous frame's symbols: linear in the
    number of joints. The frames before keep their closed forms (``closed``: H^0, H^1, …
    as far as they were multiplied out)."""
    named_from = next((i for i, frame in enumerate(closed)
                       if _largest(frame) > RECURSIVE_FRAME_OPERATIONS), len(closed) - 1)
    definitions: list[tuple[sp.Symbol, sp.Expr]] = []
    frames = [*closed[:named_from], _named(closed[named_from], str(named_from), definitions)]
    for link in links[named_from:]:
        budget.check(f"H_0^{len(frames)}")
        frames.append(_named(matrix_product(frames[-1], link), str(len(frames)), definitions))
    last = frames[-1]
    if robot.tool is not None:
        last = _named(matrix_product(last, placement_matrix(robot.tool)), "t", definitions)
    axes = _local_axes(robot, frames)
    return frames, last, axes, _jacobian(robot, axes, last[:3, 3]), definitions


def _named(frame: sp.Matrix, name: str, definitions: list[tuple[sp.Symbol, sp.Expr]]) -> sp.Matrix:
    """``frame`` (4×4) with each entry of its top three rows that is no number or symbol
    replaced by the symbol ``_H<name>_<row><column>``, its definition appended (names no
    robot file can use: they start with ``_``)."""
    _check_size(frame, f"H_0^{name}")
    named = frame.copy()
    for row in range(3):
        for column in range(4):
            entry = frame[row, column]
            if not entry.is_Atom:
                named[row, column] = sp.Symbol(f"_H{name}_{row}{column}", real=True)
                definitions.append((named[row, column], entry))
    return named


def _local_axes(robot: Robot, frames: list[sp.Matrix]) -> list[tuple[sp.Matrix, sp.Matrix]]:
    """Per moving joint, (axis, point) from the frames before and after its row."""
    return [_joint_axis(joint, frames[position], frames[position + 1], robot.convention)
            for position, joint in enumerate(robot.joints) if joint.is_moving]


def _jacobian(robot: Robot, axes: list[tuple[sp.Matrix, sp.Matrix]], point: sp.Matrix) -> sp.Matrix:
    """6×DOF, rows [v; ω], at ``point`` (o_n), from each moving joint's axis and point."""
    columns = [_jacobian_column(joint.type, axis, origin, point)
               for joint, (axis, origin) in zip(robot.moving_joints, axes, strict=True)]
    jacobian = sp.Matrix.hstack(*columns)
    _check_size(jacobian, "the Jacobian")
    return jacobian


def _largest(matrix: sp.Matrix) -> int:
    """Operations of the longest entry of ``matrix``, written out."""
    memo: dict[sp.Expr, int] = {}
    return max((operation_count(entry, memo) for entry in matrix), default=0)


def placement_matrix(placement: Placement | None) -> sp.Matrix:
    """4×4 of ``Trans(xyz) · Rz(yaw) · Ry(pitch) · Rx(roll)``; identity for None."""
    if placement is None:
        return sp.eye(4)
    roll, pitch, yaw = placement.rpy
    rotation = _rot_z(yaw)[:3, :3] * _rot_y(pitch)[:3, :3] * _rot_x(roll)[:3, :3]
    matrix = sp.eye(4)
    matrix[:3, :3] = rotation
    matrix[:3, 3] = sp.Matrix(placement.xyz)
    return matrix


def dh_row(joint: Joint, symbols: dict[str, sp.Symbol]) -> tuple[sp.Expr, sp.Expr, sp.Expr, sp.Expr]:
    """(θ, d, a, α) of a row with its joint variable inserted: radians and length unit."""
    theta, d = joint.theta, joint.d
    if joint.type is JointType.REVOLUTE:
        theta = symbols[joint.name] + joint.offset
    elif joint.type is JointType.PRISMATIC:
        d = symbols[joint.name] + joint.offset
    assert theta is not None and d is not None
    return theta, d, joint.a, joint.alpha


def _joint_axis(joint: Joint, parent: sp.Matrix, child: sp.Matrix,
                convention: Convention) -> tuple[sp.Matrix, sp.Matrix]:
    """(direction, point) of a moving joint's axis in the chain's frame, from the frames
    before (``parent``, H^{i-1}) and after (``child``, H^i) its row."""
    if convention is Convention.STANDARD:
        return parent[:3, 2], parent[:3, 3]
    if convention is Convention.MODIFIED:
        return child[:3, 2], child[:3, 3]
    assert joint.axis is not None
    return matrix_product(child[:3, :3], sp.Matrix(joint.axis)), child[:3, 3]


def _link_transform(joint: Joint, symbols: dict[str, sp.Symbol], convention: Convention) -> sp.Matrix:
    if convention is Convention.JOINTS:
        return _joint_form_transform(joint, symbols)
    theta, d, a, alpha = dh_row(joint, symbols)
    if convention is Convention.STANDARD:
        return _rot_z(theta) * _trans(0, 0, d) * _trans(a, 0, 0) * _rot_x(alpha)
    return _rot_x(alpha) * _trans(a, 0, 0) * _rot_z(theta) * _trans(0, 0, d)


def _joint_form_transform(joint: Joint, symbols: dict[str, sp.Symbol]) -> sp.Matrix:
    """origin · (rotation about, or translation along, the axis by q + offset)."""
    origin = placement_matrix(joint.origin)
    if not joint.is_moving:
        return origin
    assert joint.axis is not None
    value = symbols[joint.name] + joint.offset
    motion = sp.eye(4)
    if joint.type is JointType.PRISMATIC:
        motion[:3, 3] = sp.Matrix(joint.axis) * value
    else:
        motion[:3, :3] = _rotation_about(joint.axis, value)
    return origin * motion


def _rotation_about(axis: tuple[sp.Expr, sp.Expr, sp.Expr], angle: sp.Expr) -> sp.Matrix:
    """Rotation by ``angle`` about the unit ``axis`` (Rodrigues); Rx, Ry, Rz (or their
    inverses) exactly for a coordinate axis, so a SCARA's rows stay as short as in DH."""
    for position, elementary in enumerate((_rot_x, _rot_y, _rot_z)):
        unit = [0, 0, 0]
        unit[position] = 1
        if list(axis) == unit:
            return elementary(angle)[:3, :3]
        if list(axis) == [-value for value in unit]:
            return elementary(-angle)[:3, :3]
    c, s = _cos_sin(angle)
    u = sp.Matrix(axis)
    cross = sp.Matrix([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return c * sp.eye(3) + (1 - c) * u * u.T + s * cross


def matrix_product(left: sp.Matrix, right: sp.Matrix) -> sp.Matrix:
    """``left * right`` for matrices of finite entries, the same expressions without the cost.

    SymPy's product multiplies every nonzero entry by zero to find infinities (``0·oo`` is
    NaN), and ``0 · entry`` asks the assumption system whether ``entry`` is finite, which on
    the nested products of a long chain walks the whole tree (a generic 14-joint chain: 30 of
    its 37 s). The entries here are finite, so products with a zero factor are left out;
    the remaining ones are summed in the same order, with the same ``Add``.
    """
    rows, inner, columns = left.rows, left.cols, right.cols
    if right.rows != inner:
        raise ValueError(f"cannot multiply {left.shape} by {right.shape}")
    left_rows = [[(k, left[i, k]) for k in range(inner) if left[i, k] != 0] for i in range(rows)]
    right_rows = [[right[k, j] for j in range(columns)] for k in range(inner)]
    entries = [[sp.Add(*[value * right_rows[k][j] for k, value in row if right_rows[k][j] != 0])
                for j in range(columns)] for row in left_rows]
    return sp.Matrix(entries) if rows else sp.zeros(0, columns)


def cross_product(left: sp.Matrix, right: sp.Matrix) -> sp.Matrix:
    """``left.cross(right)`` of two 3×1 matrices of finite entries, without the products
    with a zero factor (see :func:`matrix_product`); the same expressions."""

    def product(a: sp.Expr, b: sp.Expr) -> sp.Expr:
        return sp.S.Zero if a == 0 or b == 0 else a * b

    (a0, a1, a2), (b0, b1, b2) = left, right
    return sp.Matrix([product(a1, b2) - product(a2, b1), product(a2, b0) - product(a0, b2),
                      product(a0, b1) - product(a1, b0)])


def _check_size(matrix: sp.Matrix, what: str) -> None:
    """:func:`derive.symbolic.budget.check` with the largest written-out entry of ``matrix``."""
    budget.check(what, _largest(matrix))


def _jacobian_column(
    joint_type: JointType, axis: sp.Matrix, origin: sp.Matrix, reference_point: sp.Matrix
) -> sp.Matrix:
    budget.check("the Jacobian")
    if joint_type is JointType.REVOLUTE:
        linear = cross_product(axis, reference_point - origin).applyfunc(
            lambda entry: fold_squares(_tidy_entry(entry)))
        _check_size(linear, "a column of the Jacobian")
        return sp.Matrix.vstack(linear, axis)
    return sp.Matrix.vstack(axis, sp.zeros(3, 1))


def _tidy(matrix: sp.Matrix) -> sp.Matrix:
    return matrix.applyfunc(_tidy_entry)


def _tidy_entry(expression: sp.Expr) -> sp.Expr:
    """Fold products of sines and cosines into angle sums, where that is cheap and pays.

    ``TR10i`` compares the terms of a sum pairwise, so a sum of more than
    ``TIDY_MAX_TERMS`` terms (an arm without parallel axes, where folding gains little) is
    left in its compact factored form instead of being expanded. Expanding itself grows
    exponentially with the chain length, so an entry whose expansion could exceed
    ``EXPAND_MAX_TERMS`` terms (a cheap upper bound, :func:`expanded_terms_bound`) is not
    even expanded: a generic 12-joint chain stays a nested product that CSE keeps linear.
    The folded sum replaces the entry only if it has no more operations
    (:func:`operation_count`). Once the derivation's folding budget is spent
    (:meth:`derive.symbolic.budget.Budget.may_fold`), entries are left as they are.
    """
    budget.check("simplifying a frame")
    if expanded_terms_bound(expression, EXPAND_MAX_TERMS) > EXPAND_MAX_TERMS:
        return expression
    expanded = sp.expand(expression)
    terms = len(sp.Add.make_args(expanded))
    if terms > TIDY_MAX_TERMS or not budget.may_fold(terms):
        return expression
    folded = _fold(expanded)
    return folded if operation_count(folded) <= operation_count(expression) else expression


def _fold(expression: sp.Expr) -> sp.Expr:
    """``TR10i(expression)``, with every angle sum of more than ``FOLD_HIDDEN_ANGLE_TERMS``
    terms inside a sine or cosine replaced by a placeholder symbol while it runs.

    TR10i visits every subexpression, the angle sums too, and compares their terms pairwise;
    a sum of joint variables holds no sines or cosines, so this finds nothing there but costs
    quadratic time in the sum's length (a planar 64-joint arm: most of a minute). With the
    placeholders the result is the same expression, found in a fraction of the time. Short
    sums are left in place, so chains of up to 8 joints fold exactly as TR10i alone does.
    """
    angles = {function.args[0] for function in expression.atoms(sp.sin, sp.cos)
              if function.args[0].is_Add and len(function.args[0].args) > FOLD_HIDDEN_ANGLE_TERMS}
    if not angles:
        return TR10i(expression)
    # Names no robot file can use (they start with "_"), in a fixed order: byte-stable output.
    placeholders = {angle: sp.Symbol(f"_angle{index}", real=True)
                    for index, angle in enumerate(sorted(angles, key=sp.default_sort_key))}
    folded = TR10i(expression.xreplace(placeholders))
    return folded.xreplace({symbol: angle for angle, symbol in placeholders.items()})


def fold_squares(expression: sp.Expr) -> sp.Expr:
    """``sin²x`` → ``1 − cos²x`` where that shortens ``expression``, angle sums refolded.

    The cross products of the Jacobian leave ``sin²x · a + cos²x · a``; this makes it ``a``.
    """
    if expanded_terms_bound(expression, EXPAND_MAX_TERMS) > EXPAND_MAX_TERMS:
        return expression
    squares = {power: 1 - sp.cos(power.base.args[0]) ** 2 for power in expression.atoms(sp.Pow)
               if power.exp == 2 and isinstance(power.base, sp.sin)}
    if not squares:
        return expression
    expanded = sp.expand(expression.xreplace(squares))
    terms = len(sp.Add.make_args(expanded))
    folded = _fold(expanded) if terms <= TIDY_MAX_TERMS and budget.may_fold(terms) else expanded
    return folded if operation_count(folded) < operation_count(expression) else expression


def expanded_terms_bound(expression: sp.Expr, cap: int) -> int:
    """Upper bound on the number of terms of ``sp.expand(expression)``, saturated above ``cap``.

    Sums add their terms' bounds, products multiply them and positive integer powers raise
    them; any other node counts as one term. Shared subtrees are visited once.

    Example:
        >>> x, y = sp.symbols("x y")
        >>> expanded_terms_bound((x + y) * (x - y + 1), 100)
        6
    """
    bounds: dict[sp.Expr, int] = {}

    def bound(node: sp.Expr) -> int:
        if node in bounds:
            return bounds[node]
        if node.is_Add:
            result = min(cap + 1, sum(bound(arg) for arg in node.args))
        elif node.is_Mul:
            result = 1
            for arg in node.args:
                result = min(cap + 1, result * bound(arg))
        elif node.is_Pow and node.exp.is_Integer and node.exp > 0:
            result = min(cap + 1, bound(node.base) ** min(int(node.exp), 64))
        else:
            result = 1
        bounds[node] = result
        return result

    return bound(expression)


def operation_count(expression: sp.Expr, memo: dict[sp.Expr, int] | None = None) -> int:
    """Arithmetic operations and function calls of ``expression`` written out as a tree.

    A sum or product of k arguments counts k − 1, a power or function call 1, symbols and
    numbers 0; shared subtrees count every time they occur (as in printed text) but are
    measured once, so this is cheap even where the tree is exponentially larger than its
    graph. Pass one ``memo`` to measure many expressions that share subtrees.

    Example:
        >>> x, y = sp.symbols("x y")
        >>> operation_count(sp.cos(x) * y + 2 * x)
        4
    """
    memo = {} if memo is None else memo

    def count(node: sp.Expr) -> int:
        if node in memo:
            return memo[node]
        if not node.args:
            result = 0
        else:
            own = len(node.args) - 1 if node.is_Add or node.is_Mul else 1
            result = own + sum(count(arg) for arg in node.args)
        memo[node] = result
        return result

    return count(expression)


def substitute(
    expression: sp.Expr, values: Mapping[sp.Expr, sp.Expr], memo: dict[sp.Expr, sp.Expr] | None = None
) -> sp.Expr:
    """``expression.xreplace(values)`` for leaves (symbols), each shared subtree rebuilt once.

    ``xreplace`` rebuilds every path of the tree: on the nested products of a long chain
    without parallel axes it takes time in proportion to the written-out size (a 12-joint
    arm's Jacobian with symbolic lengths: 25 s), this in proportion to the graph (0.2 s), with
    the same result. Pass one ``memo`` for many expressions that share subtrees.

    Example:
        >>> x, y = sp.symbols("x y")
        >>> substitute(sp.cos(x) * y + x, {x: 2})
        y*cos(2) + 2
    """
    memo = {} if memo is None else memo

    def rebuilt(node: sp.Expr) -> sp.Expr:
        if node in memo:
            return memo[node]
        if not node.args:
            result = values.get(node, node)
        else:
            args = [rebuilt(arg) for arg in node.args]
            changed = any(new is not old for new, old in zip(args, node.args, strict=True))
            result = node.func(*args) if changed else node
        memo[node] = result
        return result

    return rebuilt(expression)


def _cos_sin(angle: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """cos and sin of an angle; a constant one is exact only when its square is rational.

    ``cos(pi/2)`` stays 0 and ``cos(pi/4)`` stays sqrt(2)/2, while ``cos(pi/18)`` or the
    nested radicals of ``cos(5*pi/24)`` become 17-digit floats: carrying them symbolically
    would only slow the simplification down and hide the numbers.
    """
    pair = (sp.cos(angle), sp.sin(angle))
    if angle.free_symbols:
        return pair
    return tuple(value if (value**2).is_Rational else value.evalf(FLOAT_DIGITS) for value in pair)


def _trans(x: sp.Expr, y: sp.Expr, z: sp.Expr) -> sp.Matrix:
    matrix = sp.eye(4)
    matrix[:3, 3] = sp.Matrix([x, y, z])
    return matrix


def _rot_x(angle: sp.Expr) -> sp.Matrix:
    c, s = _cos_sin(angle)
    return sp.Matrix([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def _rot_y(angle: sp.Expr) -> sp.Matrix:
    c, s = _cos_sin(angle)
    return sp.Matrix([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1]])


def _rot_z(angle: sp.Expr) -> sp.Matrix:
    c, s = _cos_sin(angle)
    return sp.Matrix([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def joint_axes_in_child_frames(kin: Kinematics) -> tuple[tuple[sp.Matrix, sp.Matrix], ...]:
    """Per moving joint, its axis ``(u, r)`` in the frame the joint's row ends in (frame i).

    ``u`` is the unit direction (3×1) the joint turns about or slides along and ``r`` (3×1) a
    point of a revolute joint's axis (length unit; zero for a prismatic joint). Both are
    constant in frame i, since the joint's own motion leaves its axis in place. Standard DH
    moves about z_{i-1} through o_{i-1}, so u = R_iᵀ z and r = −R_iᵀ p_i, taken at q_i = 0;
    modified DH moves about z_i through o_i, the joint form about its axis through o_i. This is all the dynamics recursion needs to know
    of a joint besides its link transform.
    """
    symbols = dict(zip((joint.name for joint in kin.robot.moving_joints), kin.q, strict=True))
    axes = []
    for joint, link in zip(kin.robot.joints, kin.link_transforms, strict=True):
        if not joint.is_moving:
            continue
        if kin.robot.convention is Convention.MODIFIED:
            axes.append((sp.Matrix([0, 0, 1]), sp.zeros(3, 1)))
            continue
        if kin.robot.convention is Convention.JOINTS:
            assert joint.axis is not None
            axes.append((sp.Matrix(joint.axis), sp.zeros(3, 1)))
            continue
        at_zero = link.xreplace({symbols[joint.name]: 0})
        rotation, origin = at_zero[:3, :3], at_zero[:3, 3]
        direction = (rotation.T * sp.Matrix([0, 0, 1])).applyfunc(sp.expand)
        point = (-rotation.T * origin).applyfunc(sp.expand)
        axes.append((direction, point if joint.type is JointType.REVOLUTE else sp.zeros(3, 1)))
    return tuple(axes)
