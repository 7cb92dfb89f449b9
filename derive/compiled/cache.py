"""The private cache of compiled libraries: where it is, the checks before a load, and the
atomic build.

:func:`cache_folder` is always absolute (so the dynamic loader never searches
``LD_LIBRARY_PATH`` for a bare name); :func:`writable_folder` creates it with mode 0700 and
refuses it (:class:`CacheError`) when it belongs to another user or others may write to it,
and falls back to a private temporary folder of the process (with a warning) when it cannot
be written. :func:`compile_library` writes every library with its sha256 beside it
(``.<library>.sha256``), both atomically. Before a library is loaded, :func:`open_checked`
opens it once, checks it is a regular file owned by the user and writable by nobody else,
and hashes it, and :func:`loadable` hands the loader that very open file
(``/proc/self/fd/N`` on Linux), so the bytes checked are the bytes loaded.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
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
from typing import TypeVar

FLAGS = ("-O2", "-shared", "-fPIC")
NATIVE_FLAGS = ("-march=native",)  # with FLAGS where the CPU is known (machine_flags)
CACHE_ENVIRONMENT = "DERIVE_CACHE_DIR"
LIBRARY_SUFFIX = ".dylib" if sys.platform == "darwin" else ".so"
T = TypeVar("T")


class CompilerError(RuntimeError):
    """No C compiler was found, or it rejected the source."""


class CacheError(RuntimeError):
    """A cache folder or a library in it is not safe to load: another user's, writable by
    others, a symbolic link or not a regular file, or its recorded hash does not match."""


def cache_folder() -> Path:
    """Where :func:`derive.compiled.compiled_functions` keeps its libraries (an absolute path).

    ``$DERIVE_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/derive``, else ``~/.cache/derive``;
    a relative setting is taken relative to the current folder.
    """
    if os.environ.get(CACHE_ENVIRONMENT):
        return absolute(os.environ[CACHE_ENVIRONMENT])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return absolute(Path(base) / "derive")


# Requested cache folder -> the private temporary folder used instead this process, when the
# requested one cannot be written.
_FALLBACK: dict[Path, Path] = {}


def absolute(path: str | Path) -> Path:
    """``path`` made absolute (``~`` expanded), without resolving symbolic links."""
    return Path(os.path.abspath(Path(path).expanduser()))


def check_folder(folder: Path) -> None:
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


def writable_folder(folder: Path) -> Path:
    """``folder``, created with mode 0700 if missing and checked; or, when it cannot be
    created or written, a private temporary folder of this process (with a warning)."""
    try:
        if not folder.is_dir():
            folder.mkdir(mode=0o700, parents=True)
            os.chmod(folder, 0o700)  # mkdir's mode is filtered by the umask
        check_folder(folder)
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


def search_folders(folder: Path) -> list[Path]:
    """``folder``, and the private temporary folder this process uses instead of it, if any:
    where a library built for ``folder`` may be."""
    return [folder, _FALLBACK[folder]] if folder in _FALLBACK else [folder]


def load_current(library: Path, load: Callable[[str], T]) -> T | None:
    """``load(path)``, ``path`` loading exactly ``library`` once checked, if it is there and
    matches its recorded hash; None when it is missing or stale (to be built);
    :class:`CacheError` when it is unsafe (see :func:`open_checked`)."""
    opened = open_checked(library)
    if opened is None:
        return None
    descriptor, recorded, actual = opened
    if recorded != actual:
        os.close(descriptor)
        return None
    with loadable(library, descriptor) as path:
        return load(path)


def _hash_file(library: Path) -> Path:
    return library.with_name(f".{library.name}.sha256")


def open_checked(library: Path) -> tuple[int, str | None, str] | None:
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
def loadable(library: Path, descriptor: int) -> Iterator[str]:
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


@functools.cache
def native_target() -> str | None:
    """The CPU that ``-march=native`` compiles for, as a text for cache keys: the model and
    feature lines of /proc/cpuinfo (Linux, x86 and ARM), or None where they cannot be read."""
    try:
        lines = Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return None
    keys = ("vendor_id", "model name", "flags", "CPU implementer", "CPU part", "Features")
    seen = {line.split(":", 1)[0].strip(): line.split(":", 1)[1].strip()
            for line in lines if ":" in line and line.split(":", 1)[0].strip() in keys}
    return "; ".join(f"{key}: {value}" for key, value in sorted(seen.items())) or None


def machine_flags() -> tuple[str, ...]:
    """The compiler flags of every library: FLAGS, and NATIVE_FLAGS where
    :func:`native_target` knows the CPU (the code is then specialised to it, e.g. fused
    multiply-adds: 1.5× faster dynamics derivatives; the CPU is part of every cache key, so
    a cache folder shared with another kind of machine gets libraries of its own)."""
    return FLAGS + NATIVE_FLAGS if native_target() is not None else FLAGS


def compile_library(compiler: str, source: Path, library: Path, mode: int = 0o755,
                    extra_flags: Sequence[str] = ()) -> None:
    """Compile ``source`` into ``library`` atomically (a temporary file, then a rename), with
    ``mode``, and record its sha256 beside it (also written atomically). Compiled with
    :func:`machine_flags`; a compiler that rejects NATIVE_FLAGS is asked again without them."""
    library.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(dir=library.parent, prefix=f".{library.name}.",
                                             suffix=".tmp")
    os.close(descriptor)
    try:
        def run(flags: Sequence[str]) -> subprocess.CompletedProcess[str]:
            return subprocess.run([compiler, *flags, *extra_flags, "-o", temporary, str(source), "-lm"],
                                  capture_output=True, text=True, check=False)

        result = run(machine_flags())
        if result.returncode != 0 and machine_flags() != FLAGS:
            result = run(FLAGS)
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
