"""Compiled path: CasADi-generated C, built with the system C compiler and called from Python.

Two ways in:

- :func:`compiled_functions` (the fast path): ``compiled_functions("puma560")`` returns an
  object with the generated NumPy module's API (``transforms``, ``forward``, ``jacobian``,
  ``twist``, same shapes, optional ``out=``) evaluated by compiled C. The first call for a
  robot derives it, writes C for dense versions of the CasADi module's Functions and for
  ``map``-ped batches of them, and compiles it into the cache folder (:func:`cache_folder`);
  later calls, in any process, load the library at once. The cache key covers the robot
  file's content, the code and templates of derive, the SymPy and CasADi versions, the
  compiler and its flags. A single configuration goes through ``Function.buffer()`` with
  preallocated input and output buffers; a batch through the mapped Functions, whose
  buffers point straight into the caller's arrays.
- :func:`compile_casadi_c` and :func:`load_compiled`, for the C that
  ``derive generate ROBOT --targets casadi-c --out DIR`` writes: compile
  ``DIR/<robot>/kinematics_casadi.c`` into a shared library (cached by a hash of the source,
  the compiler and its flags) and load one of its functions as a ``casadi.Function``.

Nothing is compiled on import.

Example:
    >>> from derive.compiled import compiled_functions
    >>> puma = compiled_functions("puma560")  # compiles once, then cached  # doctest: +SKIP
    >>> puma.jacobian([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]).shape  # doctest: +SKIP
    (6, 6)
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import casadi
import numpy as np
import sympy
from numpy.typing import ArrayLike

import derive
from derive.robot import Robot, load_robot

COMPILER_NAMES = ("cc", "gcc")
FLAGS = ("-O2", "-shared", "-fPIC")
CACHE_ENVIRONMENT = "DERIVE_CACHE_DIR"
MAP_SIZES = (1024, 32)  # configurations per call of the mapped Functions, largest first
ROUTINES = ("transforms", "forward", "jacobian", "twist")
LIBRARY_SUFFIX = ".dylib" if sys.platform == "darwin" else ".so"
_FLOAT64 = np.dtype(np.float64)


class CompilerError(RuntimeError):
    """No C compiler was found, or it rejected the source."""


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
    ``<stem>-<hash>.so`` (``.dylib`` on macOS), the hash covering the C source, the compiler
    path and the flags; an existing library of that name is returned without compiling.

    Args:
        c_file: a ``kinematics_casadi.c`` written by the ``casadi-c`` target.
        out_dir: folder for the library; created if missing.

    Returns:
        Path of the shared library.

    Raises:
        CompilerError: no compiler on PATH, or the compilation failed (its stderr included).
    """
    source = Path(c_file)
    compiler = find_compiler()
    key = hashlib.sha256()
    key.update("\0".join((compiler, *FLAGS)).encode())
    key.update(b"\0" + source.read_bytes())
    library = Path(out_dir) / f"{source.stem}-{key.hexdigest()[:16]}{LIBRARY_SUFFIX}"
    if not library.is_file():
        _compile(compiler, source, library)
    return library


def load_compiled(library: str | Path, name: str) -> casadi.Function:
    """The function ``name`` (e.g. ``"forward"``) of a compiled library, as a ``casadi.Function``.

    Inputs, outputs, their names and sparsity are those of the generated CasADi module's
    Function of the same name.
    """
    return casadi.external(name, str(library))


def cache_folder() -> Path:
    """Where :func:`compiled_functions` keeps its libraries.

    ``$DERIVE_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/derive``, else ``~/.cache/derive``.
    """
    if os.environ.get(CACHE_ENVIRONMENT):
        return Path(os.environ[CACHE_ENVIRONMENT])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "derive"


def compiled_source(robot: Robot) -> str:
    """C source of the dense and mapped Functions that :func:`compiled_functions` loads.

    For each routine ``name`` of the generated CasADi module, ``name`` evaluates one
    configuration with a dense output laid out as the NumPy module's result in C order
    (a transform's rows one after the other), and ``map<n>_name`` evaluates n
    configurations given as consecutive rows of an (n, DOF) array, for each n in
    ``MAP_SIZES``, into an (n, ...) array.
    """
    from derive.render import import_generated

    module = import_generated(robot, "casadi")
    generator = casadi.CodeGenerator("kinematics_compiled.c", {"prefix": f"{robot.name}_compiled"})
    for name in ROUTINES:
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


class CompiledRoutine:
    """One routine of the compiled library: its buffers and the general call.

    :meth:`evaluate` takes the routine's joint arrays (``q``, and ``qd`` for ``twist``),
    each of shape (DOF,) or (..., DOF), broadcast together, and an optional ``out``
    (C-contiguous float64, the result's shape), and returns (..., *shape) float64.
    :meth:`entry_point` wraps it in a plain function with a lean path for the common single
    call. The buffers are reused: use one object per thread.
    """

    def __init__(self, library: Path, name: str, dof: int, shape: tuple[int, ...]) -> None:
        self.name, self.dof, self.shape = name, dof, shape
        single = casadi.external(name, str(library))
        self.argument_names = tuple(single.name_in())
        self.inputs = [np.zeros(dof) for _ in self.argument_names]
        self.output = np.zeros(shape)
        self._buffer, self.trigger = single.buffer()
        for index, array in enumerate(self.inputs):
            self._buffer.set_arg(index, memoryview(array))
        self._buffer.set_res(0, memoryview(self.output))
        self._maps = [
            (size, *casadi.external(f"map{size}_{name}", str(library)).buffer())
            for size in MAP_SIZES
        ]

    def entry_point(self) -> Callable[..., np.ndarray]:
        """The routine as a function ``(q[, qd], out=None) -> array``, like the NumPy module's.

        A single configuration given as float64 arrays of shape (DOF,) without ``out`` goes
        straight to the buffers (about 0.5 µs from Python); anything else to :meth:`evaluate`.
        """
        inputs, trigger, output, evaluate = self.inputs, self.trigger, self.output, self.evaluate
        shape = (self.dof,)
        if len(inputs) == 1:
            (q_buffer,) = inputs

            def call(q: ArrayLike, out: np.ndarray | None = None) -> np.ndarray:
                array = np.asarray(q)
                if out is None and array.dtype is _FLOAT64 and array.shape == shape:
                    q_buffer[...] = array
                    trigger()
                    return output.copy()
                return evaluate((q,), out)
        else:
            q_buffer, qd_buffer = inputs

            def call(q: ArrayLike, qd: ArrayLike, out: np.ndarray | None = None) -> np.ndarray:
                array, rates = np.asarray(q), np.asarray(qd)
                if (out is None and array.dtype is _FLOAT64 and rates.dtype is _FLOAT64
                        and array.shape == shape and rates.shape == shape):
                    q_buffer[...] = array
                    qd_buffer[...] = rates
                    trigger()
                    return output.copy()
                return evaluate((q, qd), out)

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
                return self.output.copy()
            self._check_out(out, self.shape)[...] = self.output
            return out
        if out is None:
            out = np.empty(batch + self.shape)
        self._evaluate_batch(
            [np.ascontiguousarray(np.broadcast_to(a, (*batch, self.dof)).reshape(-1, self.dof))
             for a in arrays],
            self._check_out(out, batch + self.shape).reshape(-1, *self.shape),
        )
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
            flat_out[row] = self.output

    def _joint_array(self, name: str, value: ArrayLike) -> np.ndarray:
        array = np.asarray(value)
        if array.dtype.kind not in "iuf":
            raise TypeError(f"{name} must be a real numeric array, got dtype {array.dtype}")
        if array.ndim == 0 or array.shape[-1] != self.dof:
            raise ValueError(f"{name} must have shape ({self.dof},) or (..., {self.dof}), "
                             f"got {array.shape}")
        return array.astype(np.float64, copy=False)

    @staticmethod
    def _check_out(out: Any, shape: tuple[int, ...]) -> np.ndarray:
        if not isinstance(out, np.ndarray) or out.dtype != np.float64:
            kind = f"dtype {out.dtype}" if isinstance(out, np.ndarray) else type(out).__name__
            raise TypeError(f"out must be a float64 numpy.ndarray, got {kind}")
        if out.shape != shape:
            raise ValueError(f"out must have shape {shape}, got {out.shape}")
        if not (out.flags.c_contiguous and out.flags.writeable):
            raise ValueError("out must be C-contiguous and writeable")
        return out


class CompiledKinematics:
    """The four functions of the generated NumPy module on compiled C (no ``*_parametric``
    twins: parameters are baked in); see :func:`compiled_functions`. Not thread-safe: the
    routines reuse their buffers, so use one object per thread.

    Attributes:
        robot: the robot.
        library: path of the shared library in the cache.
        DOF: number of joint variables.
        routines: name → :class:`CompiledRoutine`.
        transforms, forward, jacobian, twist: functions of (q) or (q, qd) with an optional
            ``out``, returning (..., N, 4, 4), (..., 4, 4), (..., 6, DOF) (rows [v; ω], base
            frame, at o_n) and (..., 6), as the NumPy module's functions of the same names.
    """

    def __init__(self, robot: Robot, library: Path) -> None:
        self.robot, self.library, self.DOF = robot, library, robot.dof
        dof = robot.dof
        shapes = {"transforms": (len(robot.joints), 4, 4), "forward": (4, 4),
                  "jacobian": (6, dof), "twist": (6,)}
        self.routines = {name: CompiledRoutine(library, name, dof, shapes[name])
                         for name in ROUTINES}
        self.transforms = self.routines["transforms"].entry_point()
        self.forward = self.routines["forward"].entry_point()
        self.jacobian = self.routines["jacobian"].entry_point()
        self.twist = self.routines["twist"].entry_point()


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
    """
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    compiler = find_compiler()
    key = _cache_key(robot, compiler)
    library = Path(cache_dir or cache_folder()) / f"{robot.name}-{key[:24]}{LIBRARY_SUFFIX}"
    if not library.is_file():
        library.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix="derive-compiled-") as folder:
            source = Path(folder) / "kinematics_compiled.c"
            source.write_text(compiled_source(robot), encoding="utf-8")
            _compile(compiler, source, library)
    return CompiledKinematics(robot, library)


def _cache_key(robot: Robot, compiler: str) -> str:
    """sha256 of everything the library depends on: the robot (its file and its fields, so an
    edited ``Robot`` gets its own library), derive, versions, compiler."""
    key = hashlib.sha256()
    fields = [getattr(robot, field.name) for field in dataclasses.fields(robot) if field.name != "source"]
    for part in (robot.source.sha256, repr(fields), derive.__version__, sympy.__version__, casadi.__version__,
                 compiler, *FLAGS, *map(str, MAP_SIZES)):
        key.update(part.encode() + b"\0")
    for path in _derive_files():
        key.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return key.hexdigest()


def _derive_files() -> Sequence[Path]:
    """derive's own Python files and templates, in a fixed order (they shape the C)."""
    from derive.render import templates_folder

    package = Path(derive.__file__).resolve().parent
    files = [*package.rglob("*.py"), *templates_folder().rglob("*.jinja")]
    return sorted(path for path in files if "__pycache__" not in path.parts)


def _compile(compiler: str, source: Path, library: Path) -> None:
    """Compile ``source`` into ``library`` atomically (a temporary file, then a rename)."""
    library.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(dir=library.parent, prefix=f".{library.name}.",
                                             suffix=".tmp")
    os.close(descriptor)
    try:
        result = subprocess.run(
            [compiler, *FLAGS, "-o", temporary, str(source), "-lm"],
            capture_output=True, text=True, check=False,
        )
        if result.returncode != 0:
            raise CompilerError(f"{compiler} failed on {source} (exit {result.returncode}):\n"
                                + result.stderr.strip())
        os.replace(temporary, library)
    finally:
        Path(temporary).unlink(missing_ok=True)
