"""Robot files (TOML) → validated, frozen ``Robot`` records; the only reader of user input.

A robot file is untrusted: every field is type-checked, every name validated as an
identifier that is safe in generated Python, CasADi and LaTeX, every expression parsed by
:mod:`derive.model.expression`, and every error names the file, the joint, the field and what was
expected. Angles are converted to radians here (exactly: degrees × π/180); lengths stay in
the file's unit.
"""

from __future__ import annotations

import builtins
import codecs
import dataclasses
import difflib
import hashlib
import keyword
import math
import os
import re
import stat
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from importlib import resources
from pathlib import Path
from typing import Any

import sympy as sp

from derive.model.expression import (
    RESERVED_NAMES,
    ExpressionError,
    number_from_toml,
    parse_expression,
)

MAX_FILE_BYTES = 1 << 20
SNAP_TOLERANCE = 1e-6  # rad: decimal angles this close to a multiple of π/SNAP_STEPS are snapped
SNAP_STEPS = 12
MAX_JOINTS = 64
ROBOT_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")
IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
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
    "evaluate_batch position_error orientation_error yaw_error".split()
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


class Convention(Enum):
    """How the rows of a table place each frame in the previous one."""

    STANDARD = "standard"  # distal DH (Spong): A_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)
    MODIFIED = "modified"  # proximal DH (Craig): A_i = Rx(α_{i-1}) Tx(a_{i-1}) Rz(θ_i) Tz(d_i)
    JOINTS = "joints"  # joint form (URDF): A_i = origin_i · motion of q_i about/along axis_i

    @property
    def is_dh(self) -> bool:
        return self is not Convention.JOINTS


class JointType(Enum):
    """Kind of a DH row: which field, if any, is the joint variable."""

    REVOLUTE = "revolute"  # θ = q + offset
    PRISMATIC = "prismatic"  # d = q + offset
    FIXED = "fixed"  # no variable


class AngleUnit(Enum):
    """Unit of every constant angle written in a robot file."""

    DEG = "deg"
    RAD = "rad"


class RobotFileError(ValueError):
    """A robot file is missing, unreadable or invalid; the message says where and why."""


@dataclass(frozen=True)
class Parameter:
    """A named constant: a symbol in LaTeX, its value baked into numeric code."""

    name: str
    symbol: sp.Symbol
    value: sp.Expr  # exact number, in the unit of the fields that use it


@dataclass(frozen=True)
class Body:
    """Inertial data of a rigid body, in the frame it moves with (exact SymPy values).

    ``mass`` in kg; ``com`` the centre of mass in the file's length unit; ``inertia`` the
    tensor about the centre of mass in the frame's axes, kg·(length unit)², as its entries
    ``(xx, yy, zz, xy, xz, yz)`` (the tensor's own products, as URDF writes them).
    Values may contain parameter symbols.
    """

    mass: sp.Expr
    com: tuple[sp.Expr, sp.Expr, sp.Expr]
    inertia: tuple[sp.Expr, sp.Expr, sp.Expr, sp.Expr, sp.Expr, sp.Expr]

    def inertia_matrix(self) -> sp.Matrix:
        """3×3 inertia tensor about the centre of mass, kg·(length unit)²."""
        xx, yy, zz, xy, xz, yz = self.inertia
        return sp.Matrix([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


@dataclass(frozen=True)
class Drive:
    """Motor and gearbox of a joint, as roboticstoolbox-python's ``Link`` (Jm, G, B, Tc).

    ``motor_inertia`` kg·m² at the motor (reflected to the joint as G²·Jm),
    ``gear_ratio`` G, ``viscous_friction`` B and ``coulomb_friction`` (Tc⁺, Tc⁻), motor side,
    SI units. The defaults describe no motor: Jm = B = Tc = 0, G = 1.
    """

    motor_inertia: sp.Expr = sp.Integer(0)
    gear_ratio: sp.Expr = sp.Integer(1)
    viscous_friction: sp.Expr = sp.Integer(0)
    coulomb_friction: tuple[sp.Expr, sp.Expr] = (sp.Integer(0), sp.Integer(0))

    @property
    def is_trivial(self) -> bool:
        """True when the drive adds neither armature nor friction."""
        return (self.motor_inertia == 0 and self.viscous_friction == 0
                and all(value == 0 for value in self.coulomb_friction))


@dataclass(frozen=True)
class Joint:
    """One row of the table. Angles in radians, lengths in the file's unit, exact SymPy values.

    A DH row has ``theta``, ``d``, ``a`` and ``alpha``: ``theta`` is None for a revolute row and
    ``d`` is None for a prismatic row (that field is the joint variable plus ``offset``). A row
    of the joint form has instead ``origin`` (frame i−1 ← joint frame) and ``axis`` (a unit
    vector in the joint frame, which the motion leaves in place, so it is also frame i's):
    frame i is the joint frame turned about, or slid along, the axis by q + offset (URDF
    semantics). Expressions may contain parameter symbols.
    """

    index: int  # 1-based row number in the table
    name: str
    latex: str
    type: JointType
    theta: sp.Expr | None
    d: sp.Expr | None
    a: sp.Expr | None  # None in the joint form
    alpha: sp.Expr | None  # None in the joint form
    offset: sp.Expr
    limits: tuple[float, float] | None  # radians (revolute) or length unit (prismatic)
    body: Body | None = None  # the rigid body moving with frame i; None: massless
    drive: Drive = field(default_factory=Drive)
    velocity_limit: float | None = None  # rad/s (revolute) or length unit/s (prismatic)
    effort_limit: float | None = None  # N·m (revolute) or N (prismatic)
    origin: Placement | None = None  # joint form only
    axis: tuple[sp.Expr, sp.Expr, sp.Expr] | None = None  # joint form only (z for a fixed row)

    @property
    def is_moving(self) -> bool:
        return self.type is not JointType.FIXED


@dataclass(frozen=True)
class Placement:
    """A constant rigid transform ``Trans(xyz) · Rz(yaw) · Ry(pitch) · Rx(roll)`` (URDF order)."""

    xyz: tuple[sp.Expr, sp.Expr, sp.Expr]  # length unit
    rpy: tuple[sp.Expr, sp.Expr, sp.Expr]  # radians


@dataclass(frozen=True)
class Source:
    """Where a robot came from: a display path (never absolute for built-ins) and its hash."""

    path: str
    sha256: str
    builtin: bool
    selection: str = ""  # a URDF's chain: " --base LINK --tip LINK" as given

    @property
    def command_argument(self) -> str:
        """How to name this robot on the command line (with its options, e.g. --parametric)."""
        return (Path(self.path).stem if self.builtin else self.path) + self.selection


@dataclass(frozen=True)
class Robot:
    """A validated serial arm: DH rows in table order plus optional base and tool."""

    name: str
    title: str
    convention: Convention
    angle_unit: AngleUnit
    length_unit: str
    parameters: tuple[Parameter, ...]
    joints: tuple[Joint, ...]
    base: Placement | None
    tool: Placement | None
    source: Source
    payload: Body | None = None  # a body rigidly attached to the tool frame ([tool] mass, com, inertia)
    gravity: tuple[sp.Expr, sp.Expr, sp.Expr] = (sp.Integer(0), sp.Integer(0), sp.Rational(-981, 100))
    # m/s², in the world frame that [base] places the robot in
    notes: tuple[str, ...] = ()  # what the loader changed (a normalised axis, a snapped angle)
    symbolic_lengths: bool = False  # latex_lengths = "symbols": the write-up prints a_i, d_i

    @property
    def has_dynamics(self) -> bool:
        """True when the file gives inertial data (a body of some row or a payload)."""
        return self.payload is not None or any(joint.body is not None for joint in self.joints)

    @property
    def moving_joints(self) -> tuple[Joint, ...]:
        return tuple(joint for joint in self.joints if joint.is_moving)

    @property
    def dof(self) -> int:
        return len(self.moving_joints)


def builtin_robot_names() -> tuple[str, ...]:
    """Names of the robot files shipped in ``derive/robots/``, sorted."""
    folder = resources.files("derive") / "robots"
    return tuple(
        sorted(entry.name[:-5] for entry in folder.iterdir() if entry.name.endswith(".toml"))
    )


def load_robot(name_or_path: str | Path, *, base: str | None = None,
               tip: str | None = None) -> Robot:
    """Load a built-in robot by name (``"denso_hsr"``), a robot file or a URDF by path.

    ``base`` and ``tip`` choose a URDF's chain by link name (default: the root link and the
    only leaf); they are refused for a robot file, whose table is the chain.

    Raises:
        RobotFileError: the file is missing, not a regular file (a FIFO, device or folder),
            too large, not TOML or not a valid robot.
    """
    text = str(name_or_path)
    is_urdf = text.lower().endswith(".urdf")
    if (base is not None or tip is not None) and not is_urdf:
        raise RobotFileError(f"{text}: --base and --tip choose the chain of a URDF (a .urdf "
                             "file); a robot file's table is its chain")
    if isinstance(name_or_path, str) and text in builtin_robot_names():
        resource = resources.files("derive") / "robots" / f"{text}.toml"
        return parse_robot(resource.read_bytes(), f"derive/robots/{text}.toml", builtin=True)
    path = Path(name_or_path)
    if not path.exists() and not path.is_symlink():
        raise RobotFileError(unknown_robot_message(text))
    try:
        data = read_regular_file(path, MAX_FILE_BYTES)
    except OSError as error:
        raise RobotFileError(f"{path}: cannot read the robot file ({error.strerror})") from None
    except FileKindError as error:
        raise RobotFileError(f"{path}: expected a robot file (a regular file), found {error}") from None
    if len(data) > MAX_FILE_BYTES:
        raise RobotFileError(f"{path}: expected a robot file of at most {MAX_FILE_BYTES} bytes, got more")
    if is_urdf:
        return parse_urdf(data, str(path), base=base, tip=tip)
    return parse_robot(data, str(path), builtin=False)


def unknown_robot_message(text: str) -> str:
    """One line for a name that is neither a built-in robot nor a file: the closest
    built-in name (case, spaces and a ``.toml`` suffix ignored), then all of them."""
    names = builtin_robot_names()
    shown = text if text == text.strip() and text.isprintable() else repr(text)
    key = Path(text.strip()).name.lower().removesuffix(".toml")
    close = difflib.get_close_matches(key, names, n=1, cutoff=0.6)
    suggestion = f"did you mean {close[0]}? " if close else ""
    return (f"{shown}: no built-in robot and no file of that name; {suggestion}"
            "built-in robots: " + ", ".join(names))


def parse_urdf(data: bytes, path: str, *, base: str | None = None, tip: str | None = None) -> Robot:
    """The robot of a URDF's chain from ``base`` to ``tip`` (see :mod:`derive.model.urdf_input`)."""
    from derive.model.urdf_input import UrdfInputError, urdf_document

    try:
        document, notes = urdf_document(data, path, base=base, tip=tip)
    except UrdfInputError as error:
        raise RobotFileError(str(error)) from None
    selection = "".join(f" --{role} {name}" for role, name in (("base", base), ("tip", tip)) if name)
    source = Source(path=path, sha256=hashlib.sha256(data).hexdigest(), builtin=False,
                    selection=selection)
    reader = _RobotReader(document, source)
    reader.notes.extend(notes)
    return reader.read()


class FileKindError(ValueError):
    """A file that must be read is a folder, FIFO, device or socket (the message says which)."""


def read_regular_file(path: str | Path, limit: int, *, follow_symlinks: bool = True) -> bytes:
    """At most ``limit + 1`` bytes of ``path``, which must be a regular file.

    The file is opened without blocking (a FIFO is refused, not waited on) and its type is
    taken from ``fstat`` of the opened file, so a device such as ``/dev/zero`` is refused and
    a file growing meanwhile cannot exhaust memory; more than ``limit`` bytes returned means
    the file is larger than ``limit``. With ``follow_symlinks=False`` a symbolic link as the
    last component fails with ``ELOOP``.

    Raises:
        OSError: the file cannot be opened or read.
        FileKindError: it is not a regular file.
    """
    flags = os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC | (0 if follow_symlinks else os.O_NOFOLLOW)
    descriptor = os.open(path, flags)
    try:
        mode = os.fstat(descriptor).st_mode
        if not stat.S_ISREG(mode):
            raise FileKindError(_file_kind(mode))
        with open(descriptor, "rb", closefd=False) as stream:
            return stream.read(limit + 1)
    finally:
        os.close(descriptor)


def _file_kind(mode: int) -> str:
    kinds = {stat.S_ISDIR: "a folder", stat.S_ISFIFO: "a FIFO (named pipe)",
             stat.S_ISCHR: "a character device", stat.S_ISBLK: "a block device",
             stat.S_ISSOCK: "a socket"}
    return next((kind for test, kind in kinds.items() if test(mode)), "a special file")


def parse_robot(data: bytes, path: str, *, builtin: bool = False) -> Robot:
    """Validate the bytes of a robot file; ``path`` is only used in messages and headers.

    A file that starts with a UTF-8 byte-order mark is refused with a message saying so
    (TOML has no BOM; an editor that adds one can save without it).
    """
    if len(data) > MAX_FILE_BYTES:
        raise RobotFileError(
            f"{path}: expected a robot file of at most {MAX_FILE_BYTES} bytes, got {len(data)}"
        )
    if data.startswith(codecs.BOM_UTF8):
        raise RobotFileError(
            f"{path}: the file starts with a UTF-8 byte-order mark (BOM), which TOML does not "
            "allow; save the file as UTF-8 without BOM"
        )
    try:
        document = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise RobotFileError(f"{path}: expected UTF-8 text") from None
    except tomllib.TOMLDecodeError as error:
        raise RobotFileError(f"{path}: not valid TOML ({error})") from None
    except RecursionError:
        raise RobotFileError(f"{path}: not valid TOML (nested too deeply)") from None
    source = Source(path=path, sha256=hashlib.sha256(data).hexdigest(), builtin=builtin)
    robot = _RobotReader(document, source).read()
    _refuse_shared_symbols(robot)
    return robot


def _refuse_shared_symbols(robot: Robot) -> None:
    """Refuse two parameters or moving joints that print as the same LaTeX symbol.

    Parameters print as :func:`default_latex` of their names, joints as their ``latex``
    (whose default is the same rule); ``d_1`` and ``d_{1}`` are the same symbol.
    """
    symbols = [(default_latex(p.name), f"parameter {p.name!r}", f"parameter {p.name!r}")
               for p in robot.parameters]
    symbols += [(j.latex, f"joint {j.index} ({j.name})", f"joint {j.index} ({j.name}): field 'latex'")
                for j in robot.moving_joints]
    owners: dict[str, str] = {}
    for latex, owner, where in symbols:
        key = _same_symbol_key(latex)
        if key in owners:
            raise RobotFileError(
                f"{robot.source.path}: {where}: expected a symbol of its own in the write-up, "
                f"'{latex}' is already the symbol of {owners[key]}"
                + (" (set 'latex' to tell them apart)" if where.endswith("'latex'") else "")
            )
        owners[key] = owner


def _same_symbol_key(latex: str) -> str:
    """``latex`` with single-character braced subscripts unbraced: ``d_{1}`` → ``d_1``."""
    return re.sub(r"_\{(.)\}", r"_\1", latex)


def length_symbols(convention: Convention, joints: Sequence[Joint]) -> list[tuple[str, Joint]]:
    """LaTeX symbols of the non-zero constant DH lengths, for ``latex_lengths = "symbols"``:
    ``a_{i}`` (``a_{i-1}`` in the modified convention) and ``d_{i}`` of a row with a number
    there (a prismatic row's d is its variable), each with its row, e.g. ``("a_{2}", joint 2)``."""
    result = []
    for joint in joints:
        a_index = joint.index - 1 if convention is Convention.MODIFIED else joint.index
        if joint.a is not None and joint.a.is_Number and joint.a != 0:
            result.append((f"a_{{{a_index}}}", joint))
        if (joint.type is not JointType.PRISMATIC and joint.d is not None and joint.d.is_Number
                and joint.d != 0):
            result.append((f"d_{{{joint.index}}}", joint))
    return result


_TOP_LEVEL_FIELDS = (
    "name title convention angle_unit length_unit latex_lengths parameters joints base tool "
    "dynamics".split()
)
_BODY_FIELDS = ("mass", "com", "inertia")
_DRIVE_FIELDS = ("motor_inertia", "gear_ratio", "viscous_friction", "coulomb_friction")
_JOINT_FIELDS = (*"name latex type theta d a alpha origin axis offset limits".split(), *_BODY_FIELDS,
                 *_DRIVE_FIELDS, "velocity_limit", "effort_limit")
_PLACEMENT_FIELDS = ("xyz", "rpy")
_TOOL_FIELDS = (*_PLACEMENT_FIELDS, *_BODY_FIELDS)
_INERTIA_KEYS = ("xx", "yy", "zz", "xy", "xz", "yz")
_DYNAMICS_FIELDS = ("gravity",)
# Relative slack of the physical-validity checks on inertias (rounded published values).
_INERTIA_TOLERANCE = 1e-9


class _RobotReader:
    """Reads one parsed TOML document; every ``_fail`` names the file and the place."""

    def __init__(self, document: dict[str, Any], source: Source) -> None:
        self.document = document
        self.source = source
        self.names: dict[str, str] = {}  # name -> where it was defined
        self.symbols: dict[str, sp.Symbol] = {}
        self.defaults: dict[sp.Symbol, sp.Expr] = {}
        self.angle_unit = AngleUnit.DEG
        self.convention = Convention.STANDARD
        self.notes: list[str] = []
        self.costs: dict[sp.Symbol, Any] = {}  # of each parameter's default, see _parameters
        self.numeric: dict[sp.Symbol, sp.Float] = {}  # each parameter's default as a float

    def _fail(self, where: str, message: str) -> RobotFileError:
        place = f"{self.source.path}: {where}: " if where else f"{self.source.path}: "
        return RobotFileError(place + message)

    def read(self) -> Robot:
        document = self.document
        self._reject_unknown(document, _TOP_LEVEL_FIELDS, "")
        name = self._robot_name(document.get("name"))
        title = self._text(document.get("title", name), "field 'title'")
        convention = self._choice(document.get("convention", "standard"), Convention, "field 'convention'")
        self.convention = convention
        self.angle_unit = self._choice(document.get("angle_unit", "deg"), AngleUnit, "field 'angle_unit'")
        length_unit = self._text(document.get("length_unit", "m"), "field 'length_unit'")
        if not re.fullmatch(r"[A-Za-z]{1,8}", length_unit):
            raise self._fail("field 'length_unit'", f"expected a unit such as mm or m, got {length_unit!r}")
        parameters = self._parameters(document.get("parameters", {}))
        joints = self._joints(document.get("joints"))
        base = self._placement(document.get("base"), "base", _PLACEMENT_FIELDS)
        tool = self._placement(document.get("tool"), "tool", _TOOL_FIELDS)
        payload = self._body(document.get("tool") or {}, "[tool]")
        gravity = self._gravity(document.get("dynamics", {}))
        symbolic_lengths = self._latex_lengths(document.get("latex_lengths", "numbers"), joints)
        return Robot(
            name=name,
            title=title,
            convention=convention,
            angle_unit=self.angle_unit,
            length_unit=length_unit,
            parameters=parameters,
            joints=joints,
            base=base,
            tool=tool,
            source=self.source,
            payload=payload,
            gravity=gravity,
            notes=tuple(self.notes),
            symbolic_lengths=symbolic_lengths,
        )

    # -- fields ------------------------------------------------------------------------

    def _latex_lengths(self, value: Any, joints: tuple[Joint, ...]) -> bool:
        """``latex_lengths``: ``"numbers"`` (default) or ``"symbols"``, the write-up's constant
        DH lengths as the symbols of their table entries (a_{2}, d_{3}); those symbols must
        not be a joint variable's or a parameter's."""
        where = "field 'latex_lengths'"
        if value not in ("numbers", "symbols"):
            raise self._fail(where, f"expected \"numbers\" or \"symbols\", got {value!r}")
        if value == "numbers":
            return False
        if not self.convention.is_dh:
            raise self._fail(where, "\"symbols\" names DH lengths; expected a file of the "
                             "standard or modified convention")
        taken = {joint.latex: f"the variable of joint {joint.index} ({joint.name})"
                 for joint in joints if joint.is_moving}
        taken.update({default_latex(name): f"the parameter {name}" for name in self.symbols})
        for symbol, _ in length_symbols(self.convention, joints):
            if symbol in taken:
                raise self._fail(where, f"the length symbol ${symbol}$ would be {taken[symbol]}; "
                                 "expected distinct symbols (set that joint's latex)")
        return True

    def _reject_unknown(self, table: Mapping[str, Any], allowed: Any, where: str) -> None:
        for key in table:
            if key not in allowed:
                raise self._fail(
                    where,
                    f"unknown field {key!r}; expected one of: " + ", ".join(allowed),
                )

    def _robot_name(self, value: Any) -> str:
        if value is None:
            raise self._fail("field 'name'", "missing; expected a robot name matching [a-z][a-z0-9_]*")
        if not isinstance(value, str) or not ROBOT_NAME.match(value) or len(value) > 64:
            raise self._fail(
                "field 'name'",
                f"expected a robot name matching [a-z][a-z0-9_]* (at most 64 characters), "
                f"got {_show(value)}",
            )
        if keyword.iskeyword(value) or value in {"generated", "derive"}:
            raise self._fail("field 'name'", f"expected a name usable as a Python package, got {value!r}")
        return value

    def _text(self, value: Any, where: str) -> str:
        if not isinstance(value, str):
            raise self._fail(where, f"expected a string, got {_show(value)}")
        if len(value) > 200 or any(ord(char) < 32 or ord(char) == 127 for char in value):
            raise self._fail(where, "expected one line of at most 200 printable characters")
        return value

    def _choice(self, value: Any, enum: type[Enum], where: str) -> Any:
        options = [member.value for member in enum]  # type: ignore[attr-defined]
        if not isinstance(value, str) or value not in options:
            raise self._fail(
                where,
                "expected one of " + ", ".join(repr(o) for o in options) + f", got {_show(value)}",
            )
        return enum(value)

    def _identifier(self, value: Any, where: str, kind: str) -> str:
        if not isinstance(value, str):
            raise self._fail(where, f"expected a {kind} name (a string), got {_show(value)}")
        problem = None
        if not IDENTIFIER.match(value) or len(value) > 32:
            problem = "an ASCII identifier of at most 32 characters: a letter, then letters, digits or _"
        elif keyword.iskeyword(value) or keyword.issoftkeyword(value):
            problem = "a name that is not a Python keyword"
        elif hasattr(builtins, value):
            problem = "a name that is not a Python builtin"
        elif value in RESERVED_NAMES or value in GENERATED_NAMES:
            problem = "a name not used by derive itself (" + ", ".join(
                sorted(RESERVED_NAMES | GENERATED_NAMES)) + ")"
        if problem:
            raise self._fail(where, f"expected {problem}, got {value!r}")
        if value in self.names:
            raise self._fail(where, f"expected a unique name, {value!r} is already {self.names[value]}")
        return value

    def _parameters(self, table: Any) -> tuple[Parameter, ...]:
        from derive.model.expression import EXACT_FALLBACK_DIGITS, MAX_EXACT_OPERATIONS, expression_cost

        if not isinstance(table, dict):
            raise self._fail("[parameters]", f"expected a table of name = value, got {_show(table)}")
        # A default is kept exact while, written out with the earlier defaults in it, it stays
        # small; a larger one (nested radicals over parameters double per parameter) becomes a
        # float, so that no later check or printer walks an exponentially large tree.
        parameters = []
        for name, raw in table.items():
            where = f"parameter {name!r}"
            self._identifier(name, where, "parameter")
            value = self._constant(raw, where)
            if expression_cost(value, self.costs).operations <= MAX_EXACT_OPERATIONS:
                value = value.xreplace(self.defaults)
                number = sp.Float(sp.N(value, EXACT_FALLBACK_DIGITS), EXACT_FALLBACK_DIGITS)
                cost = expression_cost(value)
            else:
                value = number = sp.Float(sp.N(value.xreplace(self.numeric), EXACT_FALLBACK_DIGITS),
                                          EXACT_FALLBACK_DIGITS)
                cost = expression_cost(value)
            symbol = sp.Symbol(name, real=True)
            self.names[name] = "a parameter"
            self.symbols[name] = symbol
            self.defaults[symbol] = value
            self.numeric[symbol] = number
            self.costs[symbol] = cost
            parameters.append(Parameter(name=name, symbol=symbol, value=value))
        return tuple(parameters)

    def _joints(self, rows: Any) -> tuple[Joint, ...]:
        if rows is None:
            raise self._fail("[[joints]]", "missing; expected at least one [[joints]] table")
        if not isinstance(rows, list) or not all(isinstance(row, dict) for row in rows):
            raise self._fail("[[joints]]", "expected an array of tables ([[joints]])")
        if not rows:
            raise self._fail("[[joints]]", "expected at least one joint, got none")
        if len(rows) > MAX_JOINTS:
            raise self._fail("[[joints]]", f"expected at most {MAX_JOINTS} joints, got {len(rows)}")
        joints = tuple(self._joint(index, row) for index, row in enumerate(rows, start=1))
        if not any(joint.is_moving for joint in joints):
            raise self._fail("[[joints]]", "expected at least one revolute or prismatic joint")
        return joints

    def _joint(self, index: int, row: dict[str, Any]) -> Joint:
        raw_name = row.get("name")
        shown = isinstance(raw_name, str) and IDENTIFIER.match(raw_name) and len(raw_name) <= 32
        label = f"joint {index}" + (f" ({raw_name})" if shown else "")
        self._reject_unknown(row, _JOINT_FIELDS, label)
        if raw_name is None:
            raise self._fail(f"{label}: field 'name'", "missing; expected a joint name")
        name = self._identifier(raw_name, f"{label}: field 'name'", "joint")
        if "type" not in row:
            raise self._fail(f"{label}: field 'type'", "missing; expected 'revolute', 'prismatic' or 'fixed'")
        joint_type = self._choice(row["type"], JointType, f"{label}: field 'type'")
        fields: dict[str, sp.Expr | None] = dict.fromkeys(("theta", "d", "a", "alpha"))
        origin, axis = None, None
        if self.convention.is_dh:
            fields = self._dh_fields(row, label, joint_type)
        else:
            origin, axis = self._joint_form(row, label, joint_type)
        offset = sp.Integer(0)
        if "offset" in row:
            if joint_type is JointType.FIXED:
                raise self._fail(f"{label}: field 'offset'", "a fixed joint has no variable to offset")
            offset = self._field_value(
                row["offset"], f"{label}: field 'offset'", is_angle=joint_type is JointType.REVOLUTE,
                snap=True,
            )
        limits = self._limits(row.get("limits"), f"{label}: field 'limits'", joint_type)
        latex = self._latex(row.get("latex"), name, f"{label}: field 'latex'")
        body = self._body(row, label)
        drive = self._drive(row, label, joint_type)
        velocity_limit, effort_limit = (
            self._positive_limit(row.get(key), f"{label}: field '{key}'", joint_type)
            for key in ("velocity_limit", "effort_limit"))
        self.names[name] = f"joint {index}"
        return Joint(
            index=index,
            name=name,
            latex=latex,
            type=joint_type,
            theta=fields["theta"],
            d=fields["d"],
            a=fields["a"],  # type: ignore[arg-type]
            alpha=fields["alpha"],  # type: ignore[arg-type]
            offset=offset,
            limits=limits,
            body=body,
            drive=drive,
            velocity_limit=velocity_limit,
            effort_limit=effort_limit,
            origin=origin,
            axis=axis,
        )

    def _dh_fields(self, row: Mapping[str, Any], label: str,
                   joint_type: JointType) -> dict[str, sp.Expr | None]:
        """theta, d, a, alpha of a DH row (the joint variable's field None)."""
        for key in ("origin", "axis"):
            if key in row:
                raise self._fail(f"{label}: field '{key}'", f"'{key}' belongs to the joint form "
                                 f"(convention = \"joints\"); a {self.convention.value} DH row "
                                 "gives theta, d, a and alpha")
        variable_field = {JointType.REVOLUTE: "theta", JointType.PRISMATIC: "d"}.get(joint_type)
        fields: dict[str, sp.Expr | None] = {}
        for field in ("theta", "d", "a", "alpha"):
            where = f"{label}: field '{field}'"
            if field == variable_field:
                if field in row:
                    raise self._fail(
                        where,
                        f"a {joint_type.value} joint's {field} is its variable; "
                        f"remove '{field}' (use 'offset' for a constant shift)",
                    )
                fields[field] = None
            elif field not in row:
                raise self._fail(where, "missing; expected a number or constant expression")
            else:
                fields[field] = self._field_value(row[field], where, is_angle=field in ("theta", "alpha"),
                                                  snap=True)
        return fields

    def _joint_form(self, row: Mapping[str, Any], label: str,
                    joint_type: JointType) -> tuple[Placement, tuple[sp.Expr, sp.Expr, sp.Expr]]:
        """origin and unit axis of a joint-form row; a non-unit axis is normalised (noted)."""
        for key in ("theta", "d", "a", "alpha"):
            if key in row:
                raise self._fail(f"{label}: field '{key}'", f"a DH field; in the joint form "
                                 "(convention = \"joints\") a row gives origin and axis")
        origin = self._placement(row.get("origin", {}), f"{label}: field 'origin'", _PLACEMENT_FIELDS,
                                 bracketed=False)
        assert origin is not None
        where = f"{label}: field 'axis'"
        raw = row.get("axis", [0, 0, 1])
        if joint_type is JointType.FIXED and "axis" in row:
            raise self._fail(where, "a fixed joint has no axis")
        if not isinstance(raw, list) or len(raw) != 3:
            raise self._fail(where, f"expected [x, y, z], got {_show(raw)}")
        components = [self._constant(value, where) for value in raw]
        if any(value.free_symbols for value in components):
            raise self._fail(where, "expected numbers (a parameter in an axis would leave its "
                             f"length unknown in the _parametric functions), got {_show(raw)}")
        numbers = [self._numeric_value(value) for value in components]
        length = math.sqrt(sum(value * value for value in numbers))
        if length < 1e-9:
            raise self._fail(where, f"expected a non-zero direction, got {_show(raw)}")
        if abs(length - 1) > 1e-12:
            norm = sp.sqrt(sum(value**2 for value in components))
            components = [value / norm for value in components]
            self.notes.append(f"{label}: axis {_show(raw)} normalised to unit length")
        x, y, z = components
        return origin, (x, y, z)

    def _constant(self, raw: Any, where: str) -> sp.Expr:
        from derive.model.expression import MAX_DIGITS, MAX_EXACT_OPERATIONS, expression_cost

        try:
            if isinstance(raw, str):
                value = parse_expression(
                    raw, self.symbols, allow_pi=self.angle_unit is AngleUnit.RAD
                )
            else:
                value = number_from_toml(raw)
        except ExpressionError as error:
            raise self._fail(where, str(error)) from None
        # Measured before the parameters' values are put in (which could compute huge powers).
        cost = expression_cost(value, self.costs)
        if cost.digits > MAX_DIGITS:
            raise self._fail(where, f"expected exact numbers of at most {MAX_DIGITS} digits with "
                                    f"the parameters' values put in, {_show(raw)} needs about "
                                    f"{cost.digits:.0f}")
        exact = cost.operations <= MAX_EXACT_OPERATIONS
        numeric = value.xreplace(self.defaults if exact else self.numeric)
        try:
            number = complex(sp.N(numeric, 20))
        except (TypeError, ValueError, OverflowError, ArithmeticError):
            number = complex(math.nan)
        if not (number.imag == 0 and math.isfinite(number.real)) or abs(number.real) > 1e12:
            raise self._fail(where, f"expected a finite real value of magnitude at most 1e12, got {_show(raw)}")
        return value

    def _field_value(self, raw: Any, where: str, *, is_angle: bool, snap: bool = False) -> sp.Expr:
        """A field's exact value in radians or the length unit. With ``snap``, an angle written
        as a decimal number of radians within ``SNAP_TOLERANCE`` of a multiple of π/12
        (1.5707963, the toolbox's 1.5707963267948966) becomes that multiple, noted, so closed
        forms stay exact and short."""
        value = self._constant(raw, where)
        if is_angle and self.angle_unit is AngleUnit.DEG:
            value = value * sp.pi / 180
        elif is_angle and snap and isinstance(raw, float):
            steps = round(raw * SNAP_STEPS / math.pi)
            if steps and abs(raw - steps * math.pi / SNAP_STEPS) <= SNAP_TOLERANCE:
                value = steps * sp.pi / SNAP_STEPS
                if abs(raw - steps * math.pi / SNAP_STEPS) > 1e-12:  # more than a double's rounding
                    self.notes.append(f"{where}: {raw!r} snapped to {value}")
        return value

    def _limits(self, raw: Any, where: str, joint_type: JointType) -> tuple[float, float] | None:
        if raw is None:
            return None
        if joint_type is JointType.FIXED:
            raise self._fail(where, "a fixed joint has no limits")
        if not isinstance(raw, list) or len(raw) != 2:
            raise self._fail(where, f"expected [low, high], got {_show(raw)}")
        low, high = (
            float(self._field_value(value, where, is_angle=joint_type is JointType.REVOLUTE).xreplace(self.defaults))
            for value in raw
        )
        if not low < high:
            raise self._fail(where, f"expected low < high, got {_show(raw)}")
        return (low, high)

    def _latex(self, raw: Any, name: str, where: str) -> str:
        if raw is None:
            return default_latex(name)
        if not isinstance(raw, str) or not LATEX_SYMBOL.match(raw):
            raise self._fail(
                where,
                "expected one symbol: a letter or Greek-letter command, optionally with a prime "
                f"and a subscript (e.g. \\phi, d_1, \\theta_{{2}}), got {_show(raw)}",
            )
        if raw == "\\pi":
            raise self._fail(where, "expected a symbol other than \\pi, which reads as the constant π")
        return raw

    def _placement(self, table: Any, field: str, allowed: tuple[str, ...], *,
                   bracketed: bool = True) -> Placement | None:
        if table is None:
            return None
        where = f"[{field}]" if bracketed else field
        if not isinstance(table, dict):
            raise self._fail(where, f"expected a table with xyz and rpy, got {_show(table)}")
        self._reject_unknown(table, allowed, where)

        def triple(key: str, is_angle: bool) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
            raw = table.get(key, [0, 0, 0])
            if not isinstance(raw, list) or len(raw) != 3:
                raise self._fail(f"{where}: field '{key}'", f"expected [x, y, z], got {_show(raw)}")
            x, y, z = (self._field_value(value, f"{where}: field '{key}'", is_angle=is_angle, snap=True)
                       for value in raw)
            return (x, y, z)

        return Placement(xyz=triple("xyz", False), rpy=triple("rpy", True))


    # -- dynamics ----------------------------------------------------------------------

    def _numeric_value(self, value: sp.Expr) -> float:
        """The value of an expression with every parameter at its default."""
        return float(value.xreplace(self.defaults))

    def _body(self, table: Mapping[str, Any], label: str) -> Body | None:
        """mass, com and inertia of a row or of [tool]; None when the table has none of them."""
        present = [key for key in _BODY_FIELDS if key in table]
        if not present:
            return None
        if "mass" not in table:
            raise self._fail(f"{label}: field 'mass'",
                             f"missing; a body with {', '.join(present)} needs a mass in kg")
        mass = self._constant(table["mass"], f"{label}: field 'mass'")
        if self._numeric_value(mass) < 0:
            raise self._fail(f"{label}: field 'mass'",
                             f"expected a mass >= 0 kg, got {_show(table['mass'])}")
        raw_com = table.get("com", [0, 0, 0])
        where = f"{label}: field 'com'"
        if not isinstance(raw_com, list) or len(raw_com) != 3:
            raise self._fail(where, f"expected [x, y, z] in the file's length unit, got {_show(raw_com)}")
        com = tuple(self._constant(value, where) for value in raw_com)
        inertia = self._inertia(table.get("inertia", {}), f"{label}: field 'inertia'")
        return Body(mass=mass, com=com, inertia=inertia)  # type: ignore[arg-type]

    def _inertia(self, raw: Any, where: str) -> tuple[sp.Expr, ...]:
        """The six entries of a tensor about the centre of mass, checked to be physical."""
        if not isinstance(raw, dict):
            raise self._fail(where, "expected a table { xx, yy, zz, xy, xz, yz } in "
                             f"kg·(length unit)², got {_show(raw)}")
        self._reject_unknown(raw, _INERTIA_KEYS, where)
        entries = tuple(self._constant(raw.get(key, 0), f"{where}: entry '{key}'")
                        for key in _INERTIA_KEYS)
        xx, yy, zz, xy, xz, yz = (self._numeric_value(entry) for entry in entries)
        tensor = [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]
        scale = max(abs(value) for row in tensor for value in row) or 1.0
        slack = _INERTIA_TOLERANCE * scale
        eigenvalues = _symmetric_eigenvalues(tensor)
        if min(eigenvalues) < -slack:
            raise self._fail(where, "expected a positive semi-definite tensor, got eigenvalues "
                             + ", ".join(f"{value:.6g}" for value in eigenvalues))
        # The principal moments of a real body satisfy the triangle inequality.
        first, second, third = sorted(eigenvalues)
        if first + second < third - slack:
            raise self._fail(where, "expected principal moments that satisfy the triangle "
                             f"inequality (each at most the sum of the others), got {first:.6g}, "
                             f"{second:.6g}, {third:.6g}")
        return entries

    def _drive(self, row: Mapping[str, Any], label: str, joint_type: JointType) -> Drive:
        present = [key for key in _DRIVE_FIELDS if key in row]
        if not present:
            return Drive()
        if joint_type is JointType.FIXED:
            raise self._fail(f"{label}: field '{present[0]}'", "a fixed joint has no motor")
        values: dict[str, Any] = {}
        for key in ("motor_inertia", "gear_ratio", "viscous_friction"):
            if key in row:
                values[key] = self._constant(row[key], f"{label}: field '{key}'")
        if "motor_inertia" in values and self._numeric_value(values["motor_inertia"]) < 0:
            raise self._fail(f"{label}: field 'motor_inertia'", "expected a value >= 0 kg·m², "
                             f"got {_show(row['motor_inertia'])}")
        if "gear_ratio" in values and self._numeric_value(values["gear_ratio"]) == 0:
            raise self._fail(f"{label}: field 'gear_ratio'", "expected a non-zero gear ratio")
        if "viscous_friction" in values and self._numeric_value(values["viscous_friction"]) < 0:
            raise self._fail(f"{label}: field 'viscous_friction'", "expected a value >= 0, got "
                             f"{_show(row['viscous_friction'])}")
        if "coulomb_friction" in row:
            where = f"{label}: field 'coulomb_friction'"
            raw = row["coulomb_friction"]
            if not isinstance(raw, list) or len(raw) != 2:
                raise self._fail(where, f"expected [Tc+, Tc-] (motor side, as the toolbox's "
                                 f"Link.Tc), got {_show(raw)}")
            positive, negative = (self._constant(value, where) for value in raw)
            if self._numeric_value(positive) < 0 or self._numeric_value(negative) > 0:
                raise self._fail(where, "expected Tc+ >= 0 (friction for positive velocity) "
                                 f"and Tc- <= 0, got {_show(raw)}")
            values["coulomb_friction"] = (positive, negative)
        return Drive(**values)

    def _positive_limit(self, raw: Any, where: str, joint_type: JointType) -> float | None:
        if raw is None:
            return None
        if joint_type is JointType.FIXED:
            raise self._fail(where, "a fixed joint has no velocity or effort limit")
        value = self._numeric_value(self._constant(raw, where))
        if not value > 0:
            raise self._fail(where, f"expected a positive limit, got {_show(raw)}")
        return value

    def _gravity(self, table: Any) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
        if not isinstance(table, dict):
            raise self._fail("[dynamics]", f"expected a table with gravity, got {_show(table)}")
        self._reject_unknown(table, _DYNAMICS_FIELDS, "[dynamics]")
        raw = table.get("gravity", [0, 0, -9.81])
        where = "[dynamics]: field 'gravity'"
        if not isinstance(raw, list) or len(raw) != 3:
            raise self._fail(where, f"expected [x, y, z] in m/s² (world frame), got {_show(raw)}")
        x, y, z = (self._constant(value, where) for value in raw)
        return (x, y, z)


def _symmetric_eigenvalues(matrix: list[list[float]]) -> list[float]:
    """Eigenvalues of a symmetric 3×3 matrix (closed form; no NumPy on the loading path)."""
    (a, d, e), (_, b, f), (_, _, c) = matrix
    off = d * d + e * e + f * f
    if off == 0:
        return sorted([a, b, c])
    mean = (a + b + c) / 3
    p = math.sqrt(((a - mean) ** 2 + (b - mean) ** 2 + (c - mean) ** 2 + 2 * off) / 6)
    if p == 0:
        return [mean, mean, mean]
    shifted = [[(a - mean) / p, d / p, e / p], [d / p, (b - mean) / p, f / p], [e / p, f / p, (c - mean) / p]]
    (s11, s12, s13), (_, s22, s23), (_, _, s33) = shifted
    determinant = (s11 * (s22 * s33 - s23 * s23) - s12 * (s12 * s33 - s23 * s13)
                   + s13 * (s12 * s23 - s22 * s13))
    angle = math.acos(max(-1.0, min(1.0, determinant / 2))) / 3
    largest = mean + 2 * p * math.cos(angle)
    smallest = mean + 2 * p * math.cos(angle + 2 * math.pi / 3)
    return sorted([smallest, 3 * mean - largest - smallest, largest])


def describe_robot(robot: Robot) -> str:
    """A readable summary like the MATLAB toolbox's ``showdetails``: table, joints, frames."""
    unit = robot.angle_unit.value
    length = robot.length_unit
    if robot.convention.is_dh:
        headers = ["Idx", "Joint", "Type", f"theta [{unit}]", f"d [{length}]", f"a [{length}]",
                   f"alpha [{unit}]", "Limits"]
        cells = [_dh_text(robot, joint) for joint in robot.joints]
    else:
        headers = ["Idx", "Joint", "Type", f"origin xyz [{length}]", f"origin rpy [{unit}]",
                   "axis", "offset", "Limits"]
        cells = [_joint_form_text(robot, joint) for joint in robot.joints]
    rows = [[str(joint.index), joint.name, joint.type.value, *cell, _limits_text(robot, joint)]
            for joint, cell in zip(robot.joints, cells, strict=True)]
    widths = [max(len(row[column]) for row in [headers, *rows]) for column in range(len(headers))]

    def line(cells: list[str]) -> str:
        return "  ".join(cell.ljust(width) for cell, width in zip(cells, widths, strict=True)).rstrip()

    moving = ", ".join(f"{joint.name} ({joint.type.value})" for joint in robot.moving_joints)
    parts = [
        f"Robot: {robot.name} ({robot.title})",
        f"Source: {robot.source.path} (sha256 {robot.source.sha256[:12]}...)",
        f"Convention: {robot.convention.value}{' DH' if robot.convention.is_dh else ' (origin, axis)'}; "
        f"angles in {unit}, lengths in {length}; {_count(len(robot.joints), 'row')}, {robot.dof} DOF",
        "",
        line(headers),
        line(["-" * width for width in widths]),
        *(line(row) for row in rows),
        "",
        f"Joint variables q: {moving}",
        "Parameters: " + (", ".join(f"{p.name} = {_value_text(p.value)}" for p in robot.parameters) or "none"),
        f"Frames: 0 (base{', with [base] transform' if robot.base else ''}) -> "
        + " -> ".join(str(joint.index) for joint in robot.joints)
        + (" -> tool" if robot.tool else ""),
        f"Jacobian: 6x{robot.dof}, rows [v; omega], base frame, at the origin of the "
        + ("tool frame" if robot.tool else f"frame {len(robot.joints)}"),
        _dynamics_text(robot),
        *(f"Note: {note}" for note in robot.notes),
    ]
    return "\n".join(parts)


def _joint_form_text(robot: Robot, joint: Joint) -> list[str]:
    """origin xyz, origin rpy (the file's angle unit), axis and offset of a joint-form row."""
    assert joint.origin is not None

    def angle(value: sp.Expr) -> sp.Expr:
        return value * 180 / sp.pi if robot.angle_unit is AngleUnit.DEG else value

    def triple(values: Sequence[sp.Expr]) -> str:
        return "[" + ", ".join(_value_text(value) for value in values) + "]"

    offset = angle(joint.offset) if joint.type is JointType.REVOLUTE else joint.offset
    return [triple(joint.origin.xyz), triple([angle(value) for value in joint.origin.rpy]),
            triple(joint.axis) if joint.is_moving and joint.axis else "-",
            _value_text(offset) if joint.is_moving else "-"]


def _dynamics_text(robot: Robot) -> str:
    """One line on the inertial data: each body's mass, the payload and gravity."""
    if not robot.has_dynamics:
        return "Dynamics: none (no mass, com or inertia in the file)"
    masses = [f"{joint.name} {_value_text(joint.body.mass)}" for joint in robot.joints
              if joint.body is not None]
    if robot.payload is not None:
        masses.append(f"payload {_value_text(robot.payload.mass)}")
    gravity = ", ".join(_value_text(value) for value in robot.gravity)
    return f"Dynamics: masses [kg] {', '.join(masses)}; gravity [{gravity}] m/s^2 (world)"


def _dh_text(robot: Robot, joint: Joint) -> list[str]:
    def angle(value: sp.Expr) -> sp.Expr:
        return value * 180 / sp.pi if robot.angle_unit is AngleUnit.DEG else value

    def variable(value: sp.Expr) -> str:
        return joint.name if value == 0 else f"{joint.name} + {_value_text(value)}"

    theta = variable(angle(joint.offset)) if joint.type is JointType.REVOLUTE else _value_text(angle(joint.theta))
    d = variable(joint.offset) if joint.type is JointType.PRISMATIC else _value_text(joint.d)
    return [theta, d, _value_text(joint.a), _value_text(angle(joint.alpha))]


def _value_text(value: sp.Expr) -> str:
    """A number as a short decimal (0.4318, not 2159/5000); an expression with its symbols."""
    if value.is_number:
        return f"{float(value):.10g}"
    return sp.sstr(value.evalf(10)).replace(".000000000", "")


def _count(number: int, noun: str) -> str:
    return f"{number} {noun}" + ("" if number == 1 else "s")


def _limits_text(robot: Robot, joint: Joint) -> str:
    """``[low, high] unit``: the file's angle unit (revolute) or length unit (prismatic)."""
    if joint.limits is None:
        return "-"
    low, high = joint.limits
    unit = robot.length_unit
    if joint.type is JointType.REVOLUTE:
        unit = robot.angle_unit.value
        if robot.angle_unit is AngleUnit.DEG:
            low, high = math.degrees(low), math.degrees(high)
    return f"[{low:g}, {high:g}] {unit}"


def without_inertial_data(robot: Robot) -> Robot:
    """``robot`` without its bodies and payload, for what needs only the kinematics (``derive
    workspace``): its modules have the same frames and Jacobian, and no dynamics is derived."""
    return dataclasses.replace(
        robot, payload=None,
        joints=tuple(dataclasses.replace(joint, body=None) for joint in robot.joints))


def with_length_parameters(robot: Robot) -> Robot:
    """``robot`` with every non-zero constant DH length (a_i, and d_i of a revolute or fixed
    row) turned into a parameter of that value, so it becomes an input of the
    ``_parametric`` functions (``derive generate ROBOT --parametric``).

    The parameters are named after the field and the row, ``a2``, ``d4`` (``a2_dh`` when a
    joint, a parameter or a generated name, or its LaTeX symbol, is taken), and follow the
    file's own parameters. Zero lengths stay zero (the closed forms keep their shape), as do
    lengths the file already writes with parameters, angles and the base and tool.

    A robot without such a length (its lengths all parameters already) is returned as it is.

    Raises:
        RobotFileError: the robot is not a DH table (a joint-form file or a URDF).
    """
    path = robot.source.path
    if not robot.convention.is_dh:
        raise RobotFileError(f"{path}: --parametric turns DH lengths (a, d) into parameters; "
                             "this chain is in the joint form (origins and axes), expected a DH table")
    taken = {joint.name for joint in robot.joints} | {p.name for p in robot.parameters}
    taken |= RESERVED_NAMES | GENERATED_NAMES
    symbols = {_same_symbol_key(default_latex(p.name)) for p in robot.parameters}
    symbols |= {_same_symbol_key(joint.latex) for joint in robot.moving_joints}
    parameters, joints = list(robot.parameters), []
    for joint in robot.joints:
        changes = {}
        for field_name in ("a", "d"):
            value = getattr(joint, field_name)
            if value is None or value.free_symbols or value == 0:
                continue  # the joint variable, a length written with parameters, or zero
            name = next((candidate for candidate in (f"{field_name}{joint.index}", f"{field_name}{joint.index}_dh")
                         if candidate not in taken
                         and _same_symbol_key(default_latex(candidate)) not in symbols), None)
            if name is None:
                raise RobotFileError(f"{path}: joint {joint.index} ({joint.name}): field {field_name!r}: "
                                     f"--parametric needs the name {field_name}{joint.index} or "
                                     f"{field_name}{joint.index}_dh, both are taken")
            taken.add(name)
            symbols.add(_same_symbol_key(default_latex(name)))
            parameter = Parameter(name, sp.Symbol(name, real=True), value)
            parameters.append(parameter)
            changes[field_name] = parameter.symbol
        joints.append(dataclasses.replace(joint, **changes) if changes else joint)
    if len(parameters) == len(robot.parameters):
        return robot
    source = dataclasses.replace(robot.source, selection=robot.source.selection + " --parametric")
    return dataclasses.replace(robot, parameters=tuple(parameters), joints=tuple(joints), source=source)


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


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
