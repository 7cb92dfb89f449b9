"""Compiled path: build the ``casadi-c`` target's C into a shared library and load it back.

``derive generate ROBOT --targets casadi-c --out DIR`` writes ``DIR/<robot>/kinematics_casadi.c``
(and its header); this module compiles that file with the system C compiler and loads its
functions as ``casadi.Function`` objects through ``casadi.external``. Libraries are cached:
the file name carries a hash of the C source, the compiler and its flags, so compiling the
same source again returns the existing library at once.

Example:
    >>> from derive.compiled import compile_casadi_c, load_compiled
    >>> library = compile_casadi_c("out/denso_hsr/kinematics_casadi.c", "build")  # doctest: +SKIP
    >>> forward = load_compiled(library, "forward")  # q (4x1) -> T_0_n (4x4)  # doctest: +SKIP
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi

COMPILER_NAMES = ("cc", "gcc")
FLAGS = ("-O2", "-shared", "-fPIC")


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
    suffix = ".dylib" if sys.platform == "darwin" else ".so"
    folder = Path(out_dir)
    library = folder / f"{source.stem}-{key.hexdigest()[:16]}{suffix}"
    if library.is_file():
        return library
    folder.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(dir=folder, prefix=f".{library.name}.", suffix=".tmp")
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
    return library


def load_compiled(library: str | Path, name: str) -> casadi.Function:
    """The function ``name`` (e.g. ``"forward"``) of a compiled library, as a ``casadi.Function``.

    Inputs, outputs, their names and sparsity are those of the generated CasADi module's
    Function of the same name.
    """
    return casadi.external(name, str(library))
