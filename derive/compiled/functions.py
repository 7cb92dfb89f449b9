"""Compiled path: CasADi-generated C, built with the system C compiler and called from Python.

Two ways in:

- :func:`compiled_functions` (the fast path): ``compiled_functions("puma560")`` returns an
  object with the generated NumPy module's API (``transforms``, ``forward``, ``jacobian``,
  ``twist``, same shapes, optional ``out=``) evaluated by compiled C. The first call for a
  robot derives it, writes C for dense versions of the CasADi module's Functions and for
  ``map``-ped batches of them, and compiles it into the cache folder (:func:`cache_folder`);
  later calls, in any process, load the library at once. The cache key covers the robot
  file's content, the code and templates of derive, the SymPy and CasADi versions, the
  compiler and its flags. A single configuration goes through a small CPython extension
  built into the same library (:mod:`derive.compiled.extension`; without the Python or NumPy
  headers, through ``Function.buffer()`` with buffers of the calling thread's own); a batch
  through the mapped Functions, whose buffers point straight into the caller's arrays.
- :func:`compile_casadi_c` and :func:`load_compiled`, for the C that
  ``derive generate ROBOT --targets casadi-c --out DIR`` writes: compile
  ``DIR/<robot>/kinematics_casadi.c`` into a shared library (cached by a hash of the source,
  the compiler and its flags) and load one of its functions as a ``casadi.Function``.

Nothing is compiled on import. Loading a cached library needs no compiler. The objects
are safe to share between threads: each thread calls through buffers of its own
(:mod:`derive.compiled.routine`).

The cache is private and checked (:mod:`derive.compiled.cache`): always an absolute folder,
of mode 0700, refused (:class:`CacheError`) when it belongs to another user or others may
write to it; every library is written atomically with its sha256 beside it, and before a
library is loaded it is opened once, checked to be a regular file owned by the user and
writable by nobody else, and hashed, and the loader is handed that very open file. A library
owned by someone else or writable by others is refused; one whose hash is missing or wrong
is rebuilt. When the cache folder cannot be written, :func:`compiled_functions` warns and
builds in a private temporary folder of the process.

Example:
    >>> from derive.compiled.functions import compiled_functions
    >>> puma = compiled_functions("puma560")  # compiles once, then cached  # doctest: +SKIP
    >>> puma.jacobian([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]).shape  # doctest: +SKIP
    (6, 6)
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import shutil
import tempfile
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import casadi
import sympy

from derive._version import __version__
from derive.compiled import extension
from derive.compiled.ik import ATAN2_PRELUDE, add_inverse_kinematics, compiled_inverse_kinematics
from derive.compiled.cache import (
    LIBRARY_SUFFIX,
    CacheError,
    CompilerError,
    absolute,
    cache_folder,
    check_folder,
    compile_library,
    load_current,
    loadable,
    machine_flags,
    native_target,
    open_checked,
    search_folders,
    writable_folder,
)
from derive.codegen import identification_routines
from derive.compiled.routine import MAP_SIZES, CompiledRoutine, checked_out
from derive.model.robot import Robot, load_robot
from derive.symbolic.inertia_check import forward_dynamics_reason
from derive.symbolic.regressor import BODY_PARAMETERS, DRIVE_PARAMETERS

COMPILER_NAMES = ("cc", "gcc")
ROUTINES = ("transforms", "forward", "jacobian", "twist", "jacobian_dot", "tool_acceleration")
DYNAMICS_ROUTINES = ("inverse_dynamics", "mass_matrix", "coriolis", "gravity", "friction",
                     "forward_dynamics", "kinetic_energy", "potential_energy", "regressor",
                     "base_regressor", "rigid_body_dynamics", "nonlinear_effects",
                     "friction_smooth", "inverse_dynamics_smooth")
# The dynamics' derivatives: stacked results (2 or 3, DOF, DOF), returned as tuples of matrices.
DERIVATIVE_ROUTINES = ("inverse_dynamics_derivatives", "forward_dynamics_derivatives")
__all__ = ["CacheError", "CompiledKinematics", "CompilerError", "cache_folder", "compile_casadi_c",
           "compiled_functions", "find_compiler", "load_compiled", "result_shapes", "routine_names"]


def find_compiler() -> str:
    """Path of the system C compiler (``cc``, else ``gcc``), or :class:`CompilerError`."""
    for name in COMPILER_NAMES:
        path = shutil.which(name)
        if path is not None:
            return path
    raise CompilerError(
        "no C compiler found: expected one of " + ", ".join(COMPILER_NAMES) + " on PATH "
        "(e.g. apt-get install gcc, or xcode-select --install)"
    )


def compile_casadi_c(c_file: str | Path, out_dir: str | Path) -> Path:
    """Compile a generated C file into a shared library in ``out_dir`` (cached).

    Runs ``<compiler> -O2 -shared -fPIC [-march=native] -o <library> <c_file> -lm``
    (:func:`~derive.compiled.cache.machine_flags`). The library's name is
    ``<stem>-<hash>.so`` (``.dylib`` on macOS), the hash covering the C source and the
    flags; its sha256 is recorded beside it (``.<name>.sha256``). An existing library of
    that name is returned without compiling (and without needing a compiler) when it is a
    regular file of the user's, writable by nobody else, and its content matches the
    recorded hash; one with a missing or wrong hash is compiled again.

    Args:
        c_file: a ``kinematics_casadi.c`` written by the ``casadi-c`` target.
        out_dir: folder for the library; created if missing.

    Returns:
        Absolute path of the shared library.

    Raises:
        CompilerError: no compiler on PATH, or the compilation failed (its stderr included).
        CacheError: a library of that name exists but is another user's or writable by
            others (it is neither loaded nor replaced).
    """
    source = Path(c_file)
    key = hashlib.sha256()
    key.update("\0".join(machine_flags()).encode())
    key.update(b"\0" + (native_target() or "").encode())
    key.update(b"\0" + source.read_bytes())
    library = absolute(out_dir) / f"{source.stem}-{key.hexdigest()[:16]}{LIBRARY_SUFFIX}"
    opened = open_checked(library)
    if opened is not None:
        descriptor, recorded, actual = opened
        os.close(descriptor)
        if recorded == actual:
            return library
    compile_library(find_compiler(), source, library, mode=0o755)
    return library


def load_compiled(library: str | Path, name: str) -> casadi.Function:
    """The function ``name`` (e.g. ``"forward"``) of a compiled library, as a ``casadi.Function``.

    Inputs, outputs, their names and sparsity are those of the generated CasADi module's
    Function of the same name. The library is loaded by its absolute path after the checks
    of :func:`compile_casadi_c` (the user's, writable by nobody else, and, when a hash was
    recorded beside it, matching it; a library you built yourself, without a recorded hash,
    is loaded after the owner and mode checks).

    Raises:
        CacheError: the library fails a check.
        FileNotFoundError: there is no such file.
    """
    path = absolute(library)
    opened = open_checked(path)
    if opened is None:
        raise FileNotFoundError(f"no compiled library at {path}")
    descriptor, recorded, actual = opened
    if recorded is not None and recorded != actual:
        os.close(descriptor)
        raise CacheError(f"{path} does not match the sha256 recorded beside it "
                         f"(.{path.name}.sha256); refusing to load it (compile it again)")
    with loadable(path, descriptor) as loadable_path:
        return casadi.external(name, loadable_path)


def routine_names(robot: Robot) -> tuple[str, ...]:
    """The routines compiled for ``robot``: the kinematics, and the dynamics and their
    derivatives if it has them (without ``forward_dynamics`` and its derivatives for a
    singular mass matrix, and without the regressors beyond ``IDENTIFICATION_MAX_DOF``
    joints, as the generated modules)."""
    if not robot.has_dynamics:
        return ROUTINES
    names = DYNAMICS_ROUTINES + DERIVATIVE_ROUTINES
    if forward_dynamics_reason(robot) is not None:
        names = tuple(name for name in names if not name.startswith("forward_dynamics"))
    if robot.dof > identification_routines.IDENTIFICATION_MAX_DOF:
        names = tuple(name for name in names if name not in ("regressor", "base_regressor"))
    return ROUTINES + names


def differentiable_names(robot: Robot) -> tuple[str, ...]:
    """The routines :meth:`CompiledKinematics.casadi_function` offers: all but the
    derivatives' (whose own second derivatives would be third order)."""
    return tuple(name for name in routine_names(robot) if name not in DERIVATIVE_ROUTINES)


def compiled_source(robot: Robot) -> str:
    """C source of the dense and mapped Functions that :func:`compiled_functions` loads.

    For each routine ``name`` of the generated CasADi module, ``name`` evaluates one
    configuration with a dense output laid out as the NumPy module's result in C order
    (a transform's rows one after the other), and ``map<n>_name`` evaluates n
    configurations given as consecutive rows of an (n, DOF) array, for each n in
    ``MAP_SIZES``, into an (n, ...) array.
    """
    return _source_and_shapes(robot)[0]


def _source_and_shapes(robot: Robot) -> tuple[str, dict[str, tuple[int, ...]], bool]:
    """:func:`compiled_source`, :func:`result_shapes` and whether the source has an
    ``inverse_kinematics``, from one derivation."""
    from derive.output.render import import_generated

    module = import_generated(robot, "casadi")
    shapes = result_shapes(robot, len(getattr(module, "BASE_PARAMETER_NAMES", ())))
    generator = casadi.CodeGenerator("kinematics_compiled.c", {"prefix": f"{robot.name}_compiled"})
    for name in routine_names(robot):
        function = getattr(module, name)
        inputs = [casadi.SX.sym(input_name, robot.dof) for input_name in function.name_in()]
        outputs = function.call(inputs)
        # CasADi stores matrices by column, so the transpose of a matrix holds its rows in order.
        dense = casadi.densify(casadi.horzcat(*(output.T for output in outputs)))
        single = casadi.Function(name, inputs, [dense], function.name_in(), ["result"])
        generator.add(single)
        for size in MAP_SIZES:
            generator.add(single.map(size, "serial"))  # named map<size>_<name>
    closed_form = add_inverse_kinematics(generator, module)  # a robot with a closed form
    with tempfile.TemporaryDirectory(prefix="derive-compiled-") as folder:
        generator.generate(f"{folder}/")
        text = (Path(folder) / "kinematics_compiled.c").read_text(encoding="utf-8")
        return (ATAN2_PRELUDE if closed_form else "") + text, shapes, closed_form


def differentiable_source(robot: Robot) -> str:
    """C source of the CasADi module's Functions, each as ``casadi_<name>`` (same inputs,
    outputs and sparsity) with the derivatives ``casadi.external`` needs for exact first and
    second derivatives (:func:`derive.codegen.casadi_c_target.add_with_derivatives`)."""
    from derive.codegen.casadi_c_target import add_with_derivatives
    from derive.output.render import import_generated

    module = import_generated(robot, "casadi")
    generator = casadi.CodeGenerator("differentiable.c", {"prefix": f"{robot.name}_differentiable"})
    for name in differentiable_names(robot):
        add_with_derivatives(generator, _renamed(getattr(module, name), f"casadi_{name}"))
    with tempfile.TemporaryDirectory(prefix="derive-compiled-") as folder:
        generator.generate(f"{folder}/")
        return (Path(folder) / "differentiable.c").read_text(encoding="utf-8")


def _renamed(function: casadi.Function, name: str) -> casadi.Function:
    """The SX Function ``function`` under another name (the C symbol), same inputs and outputs."""
    inputs = [casadi.SX.sym(input_name, function.sparsity_in(index))
              for index, input_name in enumerate(function.name_in())]
    return casadi.Function(name, inputs, function.call(inputs), function.name_in(), function.name_out())


class CompiledKinematics:
    """The functions of the generated NumPy module on compiled C (no ``*_parametric``
    twins: parameters are baked in); see :func:`compiled_functions`. Safe to share between
    threads (each thread calls through its own buffers). A robot with inertial data also
    has ``inverse_dynamics``, ``mass_matrix``, ``coriolis``, ``gravity``, ``friction``,
    ``forward_dynamics``, ``kinetic_energy``, ``potential_energy``, ``regressor`` (..., DOF,
    P), ``base_regressor`` (..., DOF, b), ``rigid_body_dynamics``, ``nonlinear_effects``,
    ``friction_smooth`` and ``inverse_dynamics_smooth``: units and shapes as the NumPy module's, the
    joint arrays given by position (only ``out`` by keyword); π, β and their names are the
    NumPy module's constants (``DYNAMIC_PARAMETERS``, ``BASE_PARAMETERS``, …), and
    ``inverse_dynamics_derivatives`` (2 matrices) and ``forward_dynamics_derivatives`` (3):
    tuples of (..., DOF, DOF) views of one compiled result (``out``: a tuple of as many
    arrays), as the NumPy module's (not offered by :meth:`casadi_function`). A robot with
    a closed-form inverse kinematics also has ``inverse_kinematics(pose[, free], out=None)``
    (..., IK_SOLUTIONS, DOF), the NumPy module's (IK_SOLUTIONS and IK_FREE_JOINT are its
    constants), from the CasADi module's Function (:mod:`derive.compiled.ik`).

    Attributes:
        robot: the robot.
        library: path of the shared library in the cache.
        DOF: number of joint variables.
        routines: name → :class:`CompiledRoutine`.
        transforms, forward, jacobian, twist: functions of (q) or (q, qd) with an optional
            ``out``, returning (..., N, 4, 4), (..., 4, 4), (..., 6, DOF) (rows [v; ω], base
            frame, at o_n) and (..., 6), as the NumPy module's functions of the same names.
    """

    def __init__(self, robot: Robot, library: Path, loadable: str | Path | None = None) -> None:
        """``loadable``: the path to hand to the loader, by default ``library`` (the caller
        has checked it; :func:`compiled_functions` passes the checked open file)."""
        self.robot, self.library, self.DOF = robot, library, robot.dof
        dof, shapes = robot.dof, result_shapes(robot, _base_count(robot, loadable or library))
        self.routines = {name: CompiledRoutine(loadable or library, name, dof, shapes[name])
                         for name in routine_names(robot)}
        self._casadi_functions: dict[str, casadi.Function] | None = None
        self._casadi_lock = threading.Lock()  # one build of the differentiable library
        for name, routine in self.routines.items():
            setattr(self, name, routine.entry_point())
        inverse = compiled_inverse_kinematics(loadable or library)  # None: no closed form
        if inverse is not None:
            self.inverse_kinematics = inverse
        # The single-call fast path in C, when the library was built as an extension.
        for name in DERIVATIVE_ROUTINES:
            if name in self.routines:
                setattr(self, name, _matrices_of(getattr(self, name), name, self.routines[name].shape))
        fast = [*self.routines, *(["inverse_kinematics"] if inverse is not None else [])]
        self.extension = extension.attach(self, loadable or library, robot.name, fast)

    def casadi_function(self, name: str) -> casadi.Function:
        """The compiled ``name`` (e.g. ``"forward"``) as a ``casadi.Function`` with the CasADi
        module's inputs, outputs and sparsity, differentiable to second order with exact
        derivatives (its forward, reverse and forward-over-reverse C), for ``Opti``.

        The first call builds a second library beside :attr:`library` (the derivatives'
        C is several times larger, so it is compiled only when asked for), cached and
        checked like the first; later calls and processes load it.

        Raises:
            KeyError: the robot has no such routine.
            CompilerError, CacheError: as for :func:`compiled_functions`.
        """
        with self._casadi_lock:
            if self._casadi_functions is None:
                self._casadi_functions = _differentiable_functions(self.robot, self.library)
        if name not in self._casadi_functions:
            raise KeyError(f"{self.robot.name} has no compiled {name!r}; expected one of "
                           + ", ".join(self._casadi_functions))
        return self._casadi_functions[name]


def compiled_functions(
    robot: Robot | str | Path, cache_dir: str | Path | None = None
) -> CompiledKinematics:
    """The robot's kinematics as compiled C: derived, generated and compiled once, then cached.

    Args:
        robot: a Robot, a built-in robot name or a robot-file path.
        cache_dir: the cache folder; default :func:`cache_folder`.

    Returns:
        An object with ``transforms``, ``forward``, ``jacobian`` and ``twist``, called like
        the generated NumPy module's functions (same shapes, units, frames and ``out=``),
        safe to share between threads.

    Raises:
        CompilerError: no C compiler on PATH, or it failed (only when not cached yet).
        CacheError: the cache folder or the robot's library in it is another user's or
            writable by others (see the module docstring).
    """
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    name = f"{robot.name}-{_cache_key(robot)[:24]}{LIBRARY_SUFFIX}"
    folder = absolute(cache_dir) if cache_dir is not None else cache_folder()
    for candidate in search_folders(folder):
        if candidate.is_dir():
            check_folder(candidate)
            loaded = _load_kinematics(robot, candidate / name)
            if loaded is not None:
                return loaded
    compiler = find_compiler()
    library = writable_folder(folder) / name
    with tempfile.TemporaryDirectory(prefix="derive-compiled-") as work:
        source = Path(work) / "kinematics_compiled.c"
        flags = extension.compile_flags()
        text, shapes, closed_form = _source_and_shapes(robot)
        if flags is not None:
            head, tail = extension.wrapper_source(robot.name, shapes, closed_form,
                                                  matrices=DERIVATIVE_ROUTINES)
            text = head + text + tail
        source.write_text(text, encoding="utf-8")
        compile_library(compiler, source, library, mode=0o700, extra_flags=flags or ())
    loaded = _load_kinematics(robot, library)
    if loaded is None:
        raise CacheError(f"{library} changed while it was being written; try again")
    return loaded


def _load_kinematics(robot: Robot, library: Path) -> CompiledKinematics | None:
    """The robot's functions from ``library`` if it is there and matches its recorded hash;
    None when it is missing or stale (to be built); :class:`CacheError` when it is unsafe."""
    return load_current(library, lambda path: CompiledKinematics(robot, library, path))


def _differentiable_functions(robot: Robot, library: Path) -> dict[str, casadi.Function]:
    """name → compiled ``casadi_<name>`` of :func:`differentiable_source`, from the library
    ``<library stem>-casadi`` beside ``library`` (or in the fallback folder), built when
    missing or stale."""
    name = f"{library.stem}-casadi{LIBRARY_SUFFIX}"

    def load(path: str) -> dict[str, casadi.Function]:
        return {routine: casadi.external(f"casadi_{routine}", path)
                for routine in differentiable_names(robot)}

    for folder in search_folders(library.parent):
        loaded = load_current(folder / name, load)
        if loaded is not None:
            return loaded
    target = writable_folder(library.parent) / name
    with tempfile.TemporaryDirectory(prefix="derive-compiled-") as work:
        source = Path(work) / "differentiable.c"
        source.write_text(differentiable_source(robot), encoding="utf-8")
        compile_library(find_compiler(), source, target, mode=0o700)
    loaded = load_current(target, load)
    if loaded is None:
        raise CacheError(f"{target} changed while it was being written; try again")
    return loaded


def result_shapes(robot: Robot, base_count: int = 0) -> dict[str, tuple[int, ...]]:
    """Shape of one configuration's result, per compiled routine (as the NumPy module's);
    ``base_count`` is b, the number of base parameters (the CasADi module's
    ``len(BASE_PARAMETER_NAMES)``), for ``base_regressor``."""
    dof = robot.dof
    shapes = {"transforms": (len(robot.joints), 4, 4), "forward": (4, 4), "jacobian": (6, dof),
              "twist": (6,), "jacobian_dot": (6, dof), "tool_acceleration": (6,),
              "inverse_dynamics": (dof,), "mass_matrix": (dof, dof),
              "coriolis": (dof, dof), "gravity": (dof,), "friction": (dof,),
              "forward_dynamics": (dof,), "kinetic_energy": (), "potential_energy": (),
              "rigid_body_dynamics": (dof,), "nonlinear_effects": (dof,),
              "friction_smooth": (dof,), "inverse_dynamics_smooth": (dof,),
              "regressor": (dof, len(BODY_PARAMETERS + DRIVE_PARAMETERS) * dof),
              "base_regressor": (dof, base_count),
              "inverse_dynamics_derivatives": (2, dof, dof),
              "forward_dynamics_derivatives": (3, dof, dof)}
    return {name: shapes[name] for name in routine_names(robot)}


def _matrices_of(stacked: Callable[..., Any], name: str,
                 shape: tuple[int, ...]) -> Callable[..., tuple[Any, ...]]:
    """``stacked`` (a compiled call returning (..., n, DOF, DOF)) as a function returning the
    n matrices (views of that result), or writing them into ``out``, a tuple of n arrays
    (..., DOF, DOF), as the NumPy module's ``inverse_dynamics_derivatives`` and
    ``forward_dynamics_derivatives`` do."""
    count = shape[0]

    def call(q: Any, qd: Any, third: Any, out: tuple[Any, ...] | None = None) -> tuple[Any, ...]:
        result = stacked(q, qd, third)
        if out is None:
            if result.ndim == 3:
                return tuple(result)
            return tuple(result[..., index, :, :] for index in range(count))
        if not isinstance(out, tuple) or len(out) != count:
            raise TypeError(f"out must be a tuple of {count} arrays, got {type(out).__name__}")
        for index, target in enumerate(out):
            checked_out(target, result.shape[:-3] + shape[1:])[...] = result[..., index, :, :]
        return out

    call.__name__ = call.__qualname__ = name
    call.stacked = stacked  # type: ignore[attr-defined]  # the extension's call, for tests
    third = "qdd" if name.startswith("inverse") else "tau"
    call.__doc__ = (f"{name}(q, qd, {third}, out=None): compiled; a tuple of {count} arrays "
                    f"(..., {shape[1]}, {shape[2]}), as the NumPy module's.")
    return call


def _base_count(robot: Robot, library: str | Path) -> int:
    """b, from the size of the compiled ``base_regressor``'s result (DOF·b), or 0 for a
    robot without inertial data. ``library`` is the checked path to hand to the loader."""
    if "base_regressor" not in routine_names(robot):
        return 0
    return casadi.external("base_regressor", str(library)).numel_out(0) // robot.dof


def _cache_key(robot: Robot) -> str:
    """sha256 of everything the library's content depends on: the robot (its file and its
    fields, so an edited ``Robot`` gets its own library), derive, the versions and the flags.

    The compiler is not part of it, so that a cached library loads where no compiler is.
    """
    key = hashlib.sha256()
    fields = [getattr(robot, field.name) for field in dataclasses.fields(robot) if field.name != "source"]
    for part in (robot.source.sha256, repr(fields), __version__, sympy.__version__, casadi.__version__,
                 *machine_flags(), native_target() or "", *map(str, MAP_SIZES),
                 extension.cache_tag()):
        key.update(part.encode() + b"\0")
    for path in _derive_files():
        key.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return key.hexdigest()


def _derive_files() -> Sequence[Path]:
    """derive's own Python files and templates, in a fixed order (they shape the C)."""
    from derive.output.render import templates_folder

    package = Path(__file__).resolve().parents[1]
    files = [*package.rglob("*.py"), *templates_folder().rglob("*.jinja")]
    return sorted(path for path in files if "__pycache__" not in path.parts)
