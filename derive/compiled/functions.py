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
  built into the same library (:mod:`derive.compiled.extension`; without the Python or NumPy headers,
  through ``Function.buffer()`` with preallocated buffers); a batch through the mapped
  Functions, whose buffers point straight into the caller's arrays.
- :func:`compile_casadi_c` and :func:`load_compiled`, for the C that
  ``derive generate ROBOT --targets casadi-c --out DIR`` writes: compile
  ``DIR/<robot>/kinematics_casadi.c`` into a shared library (cached by a hash of the source,
  the compiler and its flags) and load one of its functions as a ``casadi.Function``.

Nothing is compiled on import. Loading a cached library needs no compiler.

The cache is private and checked: :func:`cache_folder` is always absolute (so the dynamic
loader never searches ``LD_LIBRARY_PATH`` for a bare name), created with mode 0700, and
refused (:class:`CacheError`) when it belongs to another user or others may write to it.
Every library is written with its sha256 beside it (``.<library>.sha256``, written
atomically after the build); before a library is loaded it is opened once, checked to be a
regular file owned by the user and writable by nobody else, and hashed, and on Linux the
loader is handed that very open file (``/proc/self/fd/N``), so the bytes checked are the
bytes loaded. A library owned by someone else or writable by others is refused; one whose
hash is missing or wrong is rebuilt. When the cache folder cannot be written,
:func:`compiled_functions` warns and builds in a private temporary folder of the process.

Example:
    >>> from derive.compiled.functions import compiled_functions
    >>> puma = compiled_functions("puma560")  # compiles once, then cached  # doctest: +SKIP
    >>> puma.jacobian([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]).shape  # doctest: +SKIP
    (6, 6)
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import hashlib
import os
import shutil
import stat
import subprocess
import sys
import tempfile
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import casadi
import numpy as np
import sympy
from numpy.typing import ArrayLike

import derive
from derive.compiled import extension
from derive.model.robot import Robot, load_robot

COMPILER_NAMES = ("cc", "gcc")
FLAGS = ("-O2", "-shared", "-fPIC")
CACHE_ENVIRONMENT = "DERIVE_CACHE_DIR"
MAP_SIZES = (1024, 32)  # configurations per call of the mapped Functions, largest first
ROUTINES = ("transforms", "forward", "jacobian", "twist", "jacobian_dot", "tool_acceleration")
DYNAMICS_ROUTINES = ("inverse_dynamics", "mass_matrix", "coriolis", "gravity", "friction",
                     "forward_dynamics", "kinetic_energy", "potential_energy")
LIBRARY_SUFFIX = ".dylib" if sys.platform == "darwin" else ".so"
_FLOAT64 = np.dtype(np.float64)
_MASKED = np.ma.MaskedArray


class CompilerError(RuntimeError):
    """No C compiler was found, or it rejected the source."""


class CacheError(RuntimeError):
    """A cache folder or a library in it is not safe to load: another user's, writable by
    others, a symbolic link or not a regular file, or its recorded hash does not match."""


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

    Runs ``<compiler> -O2 -shared -fPIC -o <library> <c_file> -lm``. The library's name is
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
    key.update("\0".join(FLAGS).encode())
    key.update(b"\0" + source.read_bytes())
    library = _absolute(out_dir) / f"{source.stem}-{key.hexdigest()[:16]}{LIBRARY_SUFFIX}"
    opened = _open_checked(library)
    if opened is not None:
        descriptor, recorded, actual = opened
        os.close(descriptor)
        if recorded == actual:
            return library
    _compile(find_compiler(), source, library, mode=0o755)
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
    path = _absolute(library)
    opened = _open_checked(path)
    if opened is None:
        raise FileNotFoundError(f"no compiled library at {path}")
    descriptor, recorded, actual = opened
    if recorded is not None and recorded != actual:
        os.close(descriptor)
        raise CacheError(f"{path} does not match the sha256 recorded beside it "
                         f"(.{path.name}.sha256); refusing to load it (compile it again)")
    with _loadable(path, descriptor) as loadable:
        return casadi.external(name, loadable)


def cache_folder() -> Path:
    """Where :func:`compiled_functions` keeps its libraries (an absolute path).

    ``$DERIVE_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/derive``, else ``~/.cache/derive``;
    a relative setting is taken relative to the current folder.
    """
    if os.environ.get(CACHE_ENVIRONMENT):
        return _absolute(os.environ[CACHE_ENVIRONMENT])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return _absolute(Path(base) / "derive")


def routine_names(robot: Robot) -> tuple[str, ...]:
    """The routines compiled for ``robot``: the kinematics, and the dynamics if it has them."""
    return ROUTINES + (DYNAMICS_ROUTINES if robot.has_dynamics else ())


def compiled_source(robot: Robot) -> str:
    """C source of the dense and mapped Functions that :func:`compiled_functions` loads.

    For each routine ``name`` of the generated CasADi module, ``name`` evaluates one
    configuration with a dense output laid out as the NumPy module's result in C order
    (a transform's rows one after the other), and ``map<n>_name`` evaluates n
    configurations given as consecutive rows of an (n, DOF) array, for each n in
    ``MAP_SIZES``, into an (n, ...) array.
    """
    from derive.output.render import import_generated

    module = import_generated(robot, "casadi")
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
    with tempfile.TemporaryDirectory(prefix="derive-compiled-") as folder:
        generator.generate(f"{folder}/")
        return (Path(folder) / "kinematics_compiled.c").read_text(encoding="utf-8")


def differentiable_source(robot: Robot) -> str:
    """C source of the CasADi module's Functions, each as ``casadi_<name>`` (same inputs,
    outputs and sparsity) with the derivatives ``casadi.external`` needs for exact first and
    second derivatives (:func:`derive.codegen.casadi_c_target.add_with_derivatives`)."""
    from derive.codegen.casadi_c_target import add_with_derivatives
    from derive.output.render import import_generated

    module = import_generated(robot, "casadi")
    generator = casadi.CodeGenerator("differentiable.c", {"prefix": f"{robot.name}_differentiable"})
    for name in routine_names(robot):
        add_with_derivatives(generator, _renamed(getattr(module, name), f"casadi_{name}"))
    with tempfile.TemporaryDirectory(prefix="derive-compiled-") as folder:
        generator.generate(f"{folder}/")
        return (Path(folder) / "differentiable.c").read_text(encoding="utf-8")


def _renamed(function: casadi.Function, name: str) -> casadi.Function:
    """The SX Function ``function`` under another name (the C symbol), same inputs and outputs."""
    inputs = [casadi.SX.sym(input_name, function.sparsity_in(index))
              for index, input_name in enumerate(function.name_in())]
    return casadi.Function(name, inputs, function.call(inputs), function.name_in(), function.name_out())


class CompiledRoutine:
    """One routine of the compiled library: its buffers and the general call.

    :meth:`evaluate` takes the routine's joint arrays (``q``, and ``qd`` for ``twist``),
    each of shape (DOF,) or (..., DOF), broadcast together, and an optional ``out``
    (C-contiguous float64, the result's shape), and returns (..., *shape) float64.
    :meth:`entry_point` wraps it in a plain function with a lean path for the common single
    call. The buffers are reused: use one object per thread.
    """

    def __init__(self, library: str | Path, name: str, dof: int, shape: tuple[int, ...]) -> None:
        """``library``: the path to hand to ``casadi.external`` (already checked)."""
        self.name, self.dof, self.shape = name, dof, shape
        single = casadi.external(name, str(library))
        self.argument_names = tuple(single.name_in())
        self.inputs = [np.zeros(dof) for _ in self.argument_names]
        self.output = np.zeros(shape or (1,))  # a scalar result (an energy) in one entry
        self._buffer, self.trigger = single.buffer()
        for index, array in enumerate(self.inputs):
            self._buffer.set_arg(index, memoryview(array))
        self._buffer.set_res(0, memoryview(self.output))
        self._maps = [
            (size, *casadi.external(f"map{size}_{name}", str(library)).buffer())
            for size in MAP_SIZES
        ]

    def entry_point(self) -> Callable[..., np.ndarray]:
        """The routine as a function ``(q[, qd[, qdd or tau]], out=None) -> array``, like the
        NumPy module's.

        A single configuration given as float64 arrays of shape (DOF,) without ``out`` goes
        straight to the buffers (about 0.5 µs from Python); anything else to :meth:`evaluate`.
        """
        trigger, evaluate, shape = self.trigger, self.evaluate, (self.dof,)
        # The output buffer as the result's shape (a scalar's one entry as a 0-d view).
        output = self.output.reshape(self.shape)
        ndarray, double = np.ndarray, _FLOAT64
        # One closure per arity: every check inline, so a single call costs little more
        # than the C. Exactly ndarray: subclasses (masked arrays, matrices) take the
        # checked path of evaluate.
        if len(self.inputs) == 1:
            (buffer_0,) = self.inputs

            def call(q: ArrayLike, out: np.ndarray | None = None) -> np.ndarray:
                if (out is None and type(q) is ndarray and q.dtype is double and q.shape == shape):
                    buffer_0[...] = q
                    trigger()
                    return output.copy()
                return evaluate((q,), out)
        elif len(self.inputs) == 2:
            buffer_0, buffer_1 = self.inputs

            def call(q: ArrayLike, qd: ArrayLike, out: np.ndarray | None = None) -> np.ndarray:
                if (out is None and type(q) is ndarray and type(qd) is ndarray
                        and q.dtype is double and qd.dtype is double
                        and q.shape == shape and qd.shape == shape):
                    buffer_0[...] = q
                    buffer_1[...] = qd
                    trigger()
                    return output.copy()
                return evaluate((q, qd), out)
        else:
            buffer_0, buffer_1, buffer_2 = self.inputs

            def call(q: ArrayLike, qd: ArrayLike, third: ArrayLike,
                     out: np.ndarray | None = None) -> np.ndarray:
                if (out is None and type(q) is ndarray and type(qd) is ndarray
                        and type(third) is ndarray and q.dtype is double and qd.dtype is double
                        and third.dtype is double and q.shape == shape and qd.shape == shape
                        and third.shape == shape):
                    buffer_0[...] = q
                    buffer_1[...] = qd
                    buffer_2[...] = third
                    trigger()
                    return output.copy()
                return evaluate((q, qd, third), out)

        call.__name__ = call.__qualname__ = self.name
        call.__doc__ = (f"{self.name}({', '.join(self.argument_names)}, out=None): compiled; "
                        f"result (..., {', '.join(map(str, self.shape))}).")
        return call

    def evaluate(self, arguments: Sequence[ArrayLike], out: np.ndarray | None) -> np.ndarray:
        """Any call: arguments checked and broadcast, one configuration or a batch."""
        if len(arguments) != len(self.argument_names):
            raise TypeError(f"{self.name} takes {len(self.argument_names)} joint arrays "
                            f"({', '.join(self.argument_names)}), got {len(arguments)}")
        arrays = [self._joint_array(name, value)
                  for name, value in zip(self.argument_names, arguments, strict=True)]
        batch = np.broadcast_shapes(*(array.shape[:-1] for array in arrays))
        if not batch:
            for buffer, array in zip(self.inputs, arrays, strict=True):
                buffer[...] = array
            self.trigger()
            if out is None:
                return self.output.reshape(self.shape).copy()
            self._check_out(out, self.shape)[...] = self.output.reshape(self.shape)
            return out
        if out is None:
            out = np.empty(batch + self.shape)
        self._check_out(out, batch + self.shape)
        flat = [np.ascontiguousarray(np.broadcast_to(a, (*batch, self.dof)).reshape(-1, self.dof))
                for a in arrays]
        # An input that overlaps out (a view of it) is copied first: out is written block by
        # block while the inputs are still being read.
        flat = [array.copy() if np.may_share_memory(array, out) else array for array in flat]
        self._evaluate_batch(flat, out.reshape(-1, *self.shape))
        return out

    def _evaluate_batch(self, flat: list[np.ndarray], flat_out: np.ndarray) -> None:
        """Rows of ``flat`` (each (n, DOF), C order) into ``flat_out`` (n, *shape)."""
        count, start = len(flat_out), 0
        for size, buffer, trigger in self._maps:
            while count - start >= size:
                stop = start + size
                views = [memoryview(array[start:stop]) for array in flat]
                result = memoryview(flat_out[start:stop])
                for index, view in enumerate(views):
                    buffer.set_arg(index, view)
                buffer.set_res(0, result)
                trigger()
                start = stop
        for row in range(start, count):
            for buffer, array in zip(self.inputs, flat, strict=True):
                buffer[...] = array[row]
            self.trigger()
            flat_out[row] = self.output.reshape(self.shape)

    def _joint_array(self, name: str, value: ArrayLike) -> np.ndarray:
        if isinstance(value, _MASKED):
            raise TypeError(f"{name} is a masked array, whose mask would be ignored; pass "
                            f"{name}.filled(numpy.nan) or numpy.asarray({name}) to say what "
                            "the masked entries are")
        array = np.asarray(value)
        if array.dtype.kind not in "iuf":
            raise TypeError(f"{name} must be a real numeric array, got dtype {array.dtype}")
        if array.ndim == 0 or array.shape[-1] != self.dof:
            raise ValueError(f"{name} must have shape ({self.dof},) or (..., {self.dof}), "
                             f"got {array.shape}")
        return array.astype(np.float64, copy=False)

    @staticmethod
    def _check_out(out: Any, shape: tuple[int, ...]) -> np.ndarray:
        if isinstance(out, np.matrix | _MASKED):
            raise TypeError("out must be a float64 numpy.ndarray, not a "
                            f"{type(out).__module__}.{type(out).__name__}")
        if not isinstance(out, np.ndarray) or out.dtype != np.float64:
            kind = f"dtype {out.dtype}" if isinstance(out, np.ndarray) else type(out).__name__
            raise TypeError(f"out must be a float64 numpy.ndarray, got {kind}")
        if out.shape != shape:
            raise ValueError(f"out must have shape {shape}, got {out.shape}")
        if not (out.flags.c_contiguous and out.flags.writeable):
            raise ValueError("out must be C-contiguous and writeable")
        return out


class CompiledKinematics:
    """The functions of the generated NumPy module on compiled C (no ``*_parametric``
    twins: parameters are baked in); see :func:`compiled_functions`. Not thread-safe: the
    routines reuse their buffers, so use one object per thread. A robot with inertial data
    also has ``inverse_dynamics``, ``mass_matrix``, ``coriolis``, ``gravity``, ``friction``,
    ``forward_dynamics``, ``kinetic_energy`` and ``potential_energy``: units and shapes as the
    NumPy module's, the joint arrays given by position (only ``out`` by keyword).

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
        dof, shapes = robot.dof, result_shapes(robot)
        self.routines = {name: CompiledRoutine(loadable or library, name, dof, shapes[name])
                         for name in routine_names(robot)}
        self._casadi_functions: dict[str, casadi.Function] | None = None
        for name, routine in self.routines.items():
            setattr(self, name, routine.entry_point())
        # The single-call fast path in C, when the library was built as an extension.
        self.extension = extension.attach(self, loadable or library, robot.name, list(self.routines))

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
        the generated NumPy module's functions (same shapes, units, frames and ``out=``).

    Raises:
        CompilerError: no C compiler on PATH, or it failed (only when not cached yet).
        CacheError: the cache folder or the robot's library in it is another user's or
            writable by others (see the module docstring).
    """
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    name = f"{robot.name}-{_cache_key(robot)[:24]}{LIBRARY_SUFFIX}"
    folder = _absolute(cache_dir) if cache_dir is not None else cache_folder()
    for candidate in (folder, _FALLBACK.get(folder)):
        if candidate is not None and candidate.is_dir():
            _check_folder(candidate)
            loaded = _load_cached(robot, candidate / name)
            if loaded is not None:
                return loaded
    compiler = find_compiler()
    library = _writable_folder(folder) / name
    with tempfile.TemporaryDirectory(prefix="derive-compiled-") as work:
        source = Path(work) / "kinematics_compiled.c"
        flags = extension.compile_flags()
        text = compiled_source(robot)
        if flags is not None:
            head, tail = extension.wrapper_source(robot.name, result_shapes(robot))
            text = head + text + tail
        source.write_text(text, encoding="utf-8")
        _compile(compiler, source, library, mode=0o700, extra_flags=flags or ())
    loaded = _load_cached(robot, library)
    if loaded is None:
        raise CacheError(f"{library} changed while it was being written; try again")
    return loaded


def _differentiable_functions(robot: Robot, library: Path) -> dict[str, casadi.Function]:
    """name → compiled ``casadi_<name>`` of :func:`differentiable_source`, from the library
    ``<library stem>-casadi`` beside ``library`` (or in the fallback folder), built when
    missing or stale."""
    name = f"{library.stem}-casadi{LIBRARY_SUFFIX}"
    candidates = [folder / name for folder in (library.parent, _FALLBACK.get(library.parent))
                  if folder is not None]
    loaded = next(filter(None, (_load_differentiable(robot, path) for path in candidates)), None)
    if loaded is not None:
        return loaded
    target = _writable_folder(library.parent) / name
    with tempfile.TemporaryDirectory(prefix="derive-compiled-") as work:
        source = Path(work) / "differentiable.c"
        source.write_text(differentiable_source(robot), encoding="utf-8")
        _compile(find_compiler(), source, target, mode=0o700)
    loaded = _load_differentiable(robot, target)
    if loaded is None:
        raise CacheError(f"{target} changed while it was being written; try again")
    return loaded


def _load_differentiable(robot: Robot, library: Path) -> dict[str, casadi.Function] | None:
    """The ``casadi_<name>`` Functions of ``library`` if it is there and matches its recorded
    hash; None when it is missing or stale; :class:`CacheError` when it is unsafe."""
    opened = _open_checked(library)
    if opened is None:
        return None
    descriptor, recorded, actual = opened
    if recorded != actual:
        os.close(descriptor)
        return None
    with _loadable(library, descriptor) as loadable:
        return {name: casadi.external(f"casadi_{name}", loadable) for name in routine_names(robot)}


def result_shapes(robot: Robot) -> dict[str, tuple[int, ...]]:
    """Shape of one configuration's result, per compiled routine (as the NumPy module's)."""
    dof = robot.dof
    shapes = {"transforms": (len(robot.joints), 4, 4), "forward": (4, 4), "jacobian": (6, dof),
              "twist": (6,), "jacobian_dot": (6, dof), "tool_acceleration": (6,),
              "inverse_dynamics": (dof,), "mass_matrix": (dof, dof),
              "coriolis": (dof, dof), "gravity": (dof,), "friction": (dof,),
              "forward_dynamics": (dof,), "kinetic_energy": (), "potential_energy": ()}
    return {name: shapes[name] for name in routine_names(robot)}


def _load_cached(robot: Robot, library: Path) -> CompiledKinematics | None:
    """The robot's functions from ``library`` if it is there and matches its recorded hash;
    None when it is missing or stale (to be built); :class:`CacheError` when it is unsafe."""
    opened = _open_checked(library)
    if opened is None:
        return None
    descriptor, recorded, actual = opened
    if recorded != actual:
        os.close(descriptor)
        return None
    with _loadable(library, descriptor) as loadable:
        return CompiledKinematics(robot, library, loadable)


# -- the private cache -----------------------------------------------------------------------

# Requested cache folder -> the private temporary folder used instead this process, when the
# requested one cannot be written.
_FALLBACK: dict[Path, Path] = {}


def _absolute(path: str | Path) -> Path:
    """``path`` made absolute (``~`` expanded), without resolving symbolic links."""
    return Path(os.path.abspath(Path(path).expanduser()))


def _check_folder(folder: Path) -> None:
    """:class:`CacheError` unless ``folder`` is a directory of the user's that nobody else
    may write to (a folder others can write to lets them swap libraries in)."""
    info = folder.stat()
    hint = f"set {CACHE_ENVIRONMENT} to a folder of your own"
    if not stat.S_ISDIR(info.st_mode):
        raise CacheError(f"the compiled cache {folder} is not a folder; {hint}")
    if info.st_uid != os.getuid():
        raise CacheError(f"the compiled cache {folder} belongs to another user (uid "
                         f"{info.st_uid}, you are {os.getuid()}); refusing to load from it; {hint}")
    if info.st_mode & 0o022:
        raise CacheError(f"the compiled cache {folder} is writable by other users (mode "
                         f"{stat.S_IMODE(info.st_mode):o}); refusing to load from it; run "
                         f"chmod go-w {folder} or {hint}")


def _writable_folder(folder: Path) -> Path:
    """``folder``, created with mode 0700 if missing and checked; or, when it cannot be
    created or written, a private temporary folder of this process (with a warning)."""
    try:
        if not folder.is_dir():
            folder.mkdir(mode=0o700, parents=True)
            os.chmod(folder, 0o700)  # mkdir's mode is filtered by the umask
        _check_folder(folder)
        if not os.access(folder, os.W_OK | os.X_OK):
            raise PermissionError(13, "Permission denied", str(folder))
        return folder
    except (PermissionError, FileExistsError) as error:
        reason = error.strerror or str(error)
    except OSError as error:  # e.g. a read-only file system
        reason = error.strerror or str(error)
    if folder not in _FALLBACK:
        temporary = Path(tempfile.mkdtemp(prefix="derive-cache-"))
        atexit.register(shutil.rmtree, temporary, ignore_errors=True)
        _FALLBACK[folder] = temporary
        warnings.warn(
            f"derive: cannot write the compiled cache {folder} ({reason}); compiling into the "
            f"private temporary folder {temporary} for this process instead (set "
            f"{CACHE_ENVIRONMENT} to a writable folder to keep the libraries)",
            RuntimeWarning, stacklevel=3)
    return _FALLBACK[folder]


def _hash_file(library: Path) -> Path:
    return library.with_name(f".{library.name}.sha256")


def _open_checked(library: Path) -> tuple[int, str | None, str] | None:
    """``(descriptor, recorded sha256 or None, actual sha256)`` of ``library`` opened once.

    None when there is no such file. :class:`CacheError` when it is a symbolic link, not a
    regular file, another user's or writable by group or others (its recorded hash file
    likewise). The caller closes the descriptor.
    """
    try:
        descriptor = os.open(library, os.O_RDONLY | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        return None
    except OSError as error:
        if os.path.islink(library):
            raise CacheError(f"{library} is a symbolic link; refusing to load it") from None
        raise CacheError(f"cannot open {library}: {error.strerror}") from None
    try:
        _check_owner_and_mode(os.fstat(descriptor), library)
        digest = hashlib.sha256()
        while chunk := os.read(descriptor, 1 << 20):
            digest.update(chunk)
        return descriptor, _recorded_hash(_hash_file(library)), digest.hexdigest()
    except BaseException:
        os.close(descriptor)
        raise


def _check_owner_and_mode(info: os.stat_result, path: Path) -> None:
    if not stat.S_ISREG(info.st_mode):
        raise CacheError(f"{path} is not a regular file; refusing to load it")
    if info.st_uid != os.getuid():
        raise CacheError(f"{path} belongs to another user (uid {info.st_uid}, you are "
                         f"{os.getuid()}); refusing to load it (delete it to rebuild)")
    if info.st_mode & 0o022:
        raise CacheError(f"{path} is writable by other users (mode {stat.S_IMODE(info.st_mode):o}); "
                         "refusing to load it (delete it to rebuild)")


def _recorded_hash(path: Path) -> str | None:
    """The sha256 recorded in ``path`` (checked like a library), or None if it is missing or
    not a hash."""
    try:
        descriptor = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        return None
    except OSError as error:
        raise CacheError(f"cannot open {path}: {error.strerror}; refusing to trust it") from None
    with os.fdopen(descriptor, "rb") as file:
        _check_owner_and_mode(os.fstat(file.fileno()), path)
        text = file.read(100).decode("ascii", "replace").strip()
    return text if len(text) == 64 and all(c in "0123456789abcdef" for c in text) else None


@contextlib.contextmanager
def _loadable(library: Path, descriptor: int) -> Iterator[str]:
    """A path that loads exactly the file open as ``descriptor`` (which this closes).

    On Linux, a symbolic link in a fresh private folder to ``/proc/self/fd/<descriptor>``:
    the loader then maps the very file that was checked and hashed, whatever happens to the
    name meanwhile, and searches no path (CasADi also tries its own folders in front of a
    path). Elsewhere, the absolute path of ``library``.
    """
    try:
        proc = f"/proc/self/fd/{descriptor}"
        if not os.path.exists(proc):
            yield str(library)
            return
        with tempfile.TemporaryDirectory(prefix="derive-load-") as folder:
            link = Path(folder) / library.name
            os.symlink(proc, link)
            yield str(link)
    finally:
        os.close(descriptor)


def _cache_key(robot: Robot) -> str:
    """sha256 of everything the library's content depends on: the robot (its file and its
    fields, so an edited ``Robot`` gets its own library), derive, the versions and the flags.

    The compiler is not part of it, so that a cached library loads where no compiler is.
    """
    key = hashlib.sha256()
    fields = [getattr(robot, field.name) for field in dataclasses.fields(robot) if field.name != "source"]
    for part in (robot.source.sha256, repr(fields), derive.__version__, sympy.__version__, casadi.__version__,
                 *FLAGS, *map(str, MAP_SIZES), extension.cache_tag()):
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


def _compile(compiler: str, source: Path, library: Path, mode: int = 0o755,
             extra_flags: Sequence[str] = ()) -> None:
    """Compile ``source`` into ``library`` atomically (a temporary file, then a rename), with
    ``mode``, and record its sha256 beside it (also written atomically)."""
    library.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(dir=library.parent, prefix=f".{library.name}.",
                                             suffix=".tmp")
    os.close(descriptor)
    try:
        result = subprocess.run(
            [compiler, *FLAGS, *extra_flags, "-o", temporary, str(source), "-lm"],
            capture_output=True, text=True, check=False,
        )
        if result.returncode != 0:
            raise CompilerError(f"{compiler} failed on {source} (exit {result.returncode}):\n"
                                + result.stderr.strip())
        os.chmod(temporary, mode)
        digest = hashlib.sha256(Path(temporary).read_bytes()).hexdigest()
        os.replace(temporary, library)
        _write_atomically(_hash_file(library), digest + "\n", mode & 0o644)
    finally:
        Path(temporary).unlink(missing_ok=True)


def _write_atomically(path: Path, text: str, mode: int) -> None:
    descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=f"{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(descriptor, "w", encoding="ascii") as file:
            file.write(text)
        os.chmod(temporary, mode)
        os.replace(temporary, path)
    finally:
        Path(temporary).unlink(missing_ok=True)
