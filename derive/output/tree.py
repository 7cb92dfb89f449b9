"""The output tree on disk: the lock, the atomic swap of a whole folder, atomic single files.

Every write builds the new tree in a staging folder beside the old one and exchanges the
two in one system call. Files derive writes are always new files (never written in place);
the user's own files are carried into the new tree as hard links to the same file where the
file system allows, so a program holding one open (``tee gen/run.log``) keeps writing into
the tree after the swap.
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Collection, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from derive.output.manifest import MANIFEST, UsageError


def output_folder(out_dir: Path) -> Path:
    """The real folder ``out_dir`` names (symbolic links on the way resolved).

    Raises:
        UsageError: ``out_dir`` is a file, or a symbolic link to something not a folder.
    """
    out = Path(os.path.realpath(out_dir))
    if out_dir.is_symlink() and not out.is_dir():
        raise UsageError(f"{out_dir}: expected an output folder, found a symbolic link to {out}, "
                         "which is not a folder")
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out_dir}: expected an output folder, found a file")
    return out


@contextlib.contextmanager
def output_lock(
    out: Path, shown: Path, *, shared: bool = False, report: Callable[[str], None] | None = None
) -> Iterator[None]:
    """Hold ``flock`` on the folder that contains ``out`` (exclusive, or shared to read).

    The lock is on the parent folder rather than on ``out`` itself because ``out`` is
    replaced by a swap; a run that finds the lock taken reports it and waits.
    """
    descriptor = os.open(out.parent, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        mode = fcntl.LOCK_SH if shared else fcntl.LOCK_EX
        try:
            fcntl.flock(descriptor, mode | fcntl.LOCK_NB)
        except BlockingIOError:
            if report is not None:
                report(f"waiting for another derive run on {shown}")
            fcntl.flock(descriptor, mode)
        yield
    finally:
        os.close(descriptor)


def check_destination(out: Path, shown: Path, planned: Iterable[str], owned: Collection[str],
                      manifest: str = MANIFEST) -> None:
    """Refuse, before the slow work, what :func:`write_tree` would refuse after it: a file
    that is not ``owned`` (a user's) at one of the ``planned`` paths, a folder where a file
    goes, or a file where a folder goes.

    Symbolic links are not followed (derive replaces them). ``manifest`` names the folder's
    manifest in messages. Raises ``UsageError``.
    """
    for relative in planned:
        *folders, _ = relative.split("/")
        path = out
        for folder in folders:
            path = path / folder
            if not path.is_symlink() and path.exists() and not path.is_dir():
                raise UsageError(f"{shown / path.relative_to(out)}: expected a folder for "
                                 "derive's files, found a file derive did not write; move it "
                                 "away (nothing was derived or changed)")
        path = out / relative
        if path.is_symlink():
            continue
        if path.is_dir():
            raise UsageError(f"{shown / relative}: expected a file derive writes, found a "
                             "folder; move it away (nothing was derived or changed)")
        if path.exists() and relative not in owned:
            raise UsageError(f"{shown / relative}: the file exists but {manifest} does not "
                             "list it, so derive did not write it; move it away (nothing was "
                             "derived or changed)")


def write_tree(
    files: Mapping[str, str | bytes],
    out: Path,
    shown: Path,
    *,
    owned: Collection[str],
    removed: Iterable[str] = (),
    manifest: str = MANIFEST,
) -> None:
    """Replace the folder ``out`` by a tree holding ``files`` (text as UTF-8 with ``\\n``
    line ends, or bytes), all at once or not at all.

    The new tree is built in a staging folder beside ``out`` (the current tree's files
    carried over as hard links, the ``removed`` files deleted, then ``files`` written as new
    files) and swapped in with one atomic
    exchange, so an error or a killed process leaves the old tree or the new one, never a
    mix. Symbolic links where derive writes are replaced by real folders and files (the
    links' targets are never touched); an existing file at a path not in ``owned`` is the
    user's and is refused. ``shown`` is ``out`` as the user named it and ``manifest`` the
    folder's manifest, for messages.
    """
    try:
        staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.staging-"))
    except PermissionError:
        raise UsageError(f"{shown}: cannot write the output folder: its parent folder "
                         f"{out.parent} is not writable") from None
    existing = out.is_dir()
    try:
        try:
            if existing:
                _copy_tree(out, staging, shown)
            else:
                umask = os.umask(0)
                os.umask(umask)
                os.chmod(staging, 0o777 & ~umask)  # as a plain mkdir would make it
            for relative in removed:
                _remove_file(staging, relative)
            for relative, text in sorted(files.items()):
                path = _cleared_path(staging, relative, shown, owned=relative in owned,
                                     manifest=manifest)
                if isinstance(text, bytes):  # e.g. derive workspace's .npz and .png files
                    path.write_bytes(text)
                else:
                    path.write_text(text, encoding="utf-8", newline="\n")
                _remove_bytecode(path)
        except OSError as error:
            raise _as_seen_by_user(error, staging, shown) from None
        if existing:
            _swap_folders(staging, out)
        else:
            os.rename(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)  # after a swap it holds the old tree


def write_file(path: str | Path, text: str) -> Path:
    """Write one UTF-8 text file atomically: a temporary file beside it, then ``os.replace``.

    A failure or a killed process leaves the old file or the new one, never a part; the new
    file gets the permissions a plain ``open`` would give it.
    """
    target = Path(path)
    folder = target.absolute().parent
    if target.is_dir():
        raise UsageError(f"{path}: expected a file name, found a folder")
    if not folder.is_dir():
        raise FileNotFoundError(f"{path}: the folder {folder} does not exist")
    handle, temporary = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "w", encoding="utf-8", newline="\n") as stream:
            stream.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        os.replace(temporary, target)
    except BaseException:
        os.unlink(temporary)
        raise
    return target


def _swap_folders(new: Path, old: Path) -> None:
    """Exchange two folders atomically (Linux ``renameat2(RENAME_EXCHANGE)``).

    Where the system call is missing, fall back to two renames; only a crash between them
    can then leave ``old`` absent (its previous content stays in a ``.staging-`` folder).
    """
    libc = ctypes.CDLL(None, use_errno=True)
    renameat2 = getattr(libc, "renameat2", None)
    at_current_folder, rename_exchange = -100, 2
    if renameat2 is not None and renameat2(
        at_current_folder, os.fsencode(new), at_current_folder, os.fsencode(old), rename_exchange
    ) == 0:
        return
    backup = new.with_name(new.name + "-old")
    os.rename(old, backup)
    os.rename(new, old)
    os.rename(backup, new)


def _copy_tree(out: Path, staging: Path, shown: Path) -> None:
    """Carry the tree ``out`` into ``staging``: files as hard links to the same files (copies
    where the file system refuses a link), symbolic links as links; name a file that cannot
    be carried over. Nothing in ``staging`` may then be written in place (see
    :func:`_cleared_path`): a write would go through the link into the old tree."""
    try:
        shutil.copytree(out, staging, dirs_exist_ok=True, symlinks=True, copy_function=_linked)
    except shutil.Error as error:
        source, _, reason = error.args[0][0]
        raise UsageError(f"{shown / Path(source).relative_to(out)}: derive cannot copy this file "
                         f"into the new tree ({reason}); move it away") from None


def _linked(source: str, destination: str) -> None:
    """``destination`` as a second name of the file ``source``, or a copy of it where the
    file system has no hard links (or refuses one, as a protected_hardlinks kernel may)."""
    try:
        os.link(source, destination, follow_symlinks=False)
    except OSError:
        shutil.copy2(source, destination)


def _cleared_path(root: Path, relative: str, shown: Path, *, owned: bool,
                  manifest: str = MANIFEST) -> Path:
    """``root/relative`` ready to be written: real folders on the way, no link or file at it.

    Symbolic links on the way or at the path are removed (the links, not their targets), and
    so is a file derive wrote before (``owned``): it may be a hard link into the old tree.

    Raises:
        UsageError: a file where a folder must be, a folder where the file must be, or an
            existing file that is not ``owned`` (derive did not write it).
    """
    *folders, name = relative.split("/")
    path = root
    for folder in folders:
        path = path / folder
        if path.is_symlink():
            path.unlink()
        if not path.exists():
            path.mkdir()
        elif not path.is_dir():
            raise UsageError(f"{shown / path.relative_to(root)}: expected a folder for derive's "
                             "files, found a file derive did not write; move it away")
    path = path / name
    if path.is_symlink():
        path.unlink()
    elif path.is_dir():
        raise UsageError(f"{shown / relative}: expected a file derive writes, found a folder; "
                         "move it away")
    elif path.exists():
        if not owned:
            raise UsageError(f"{shown / relative}: the file exists but {manifest} does not list "
                             "it, so derive did not write it; move it away")
        path.unlink()
    return path


def _remove_file(root: Path, relative: str) -> None:
    """Delete the file (or link) ``root/relative``, unless a link or a file is on the way to it."""
    path = root
    for folder in relative.split("/")[:-1]:
        path = path / folder
        if path.is_symlink() or not path.is_dir():
            return
    path = path / relative.split("/")[-1]
    if path.is_symlink() or path.is_file():
        path.unlink()
        _remove_bytecode(path)


def _remove_bytecode(path: Path) -> None:
    """Delete the cached bytecode of the Python file ``path`` (``__pycache__/<stem>.<tag>.pyc``)."""
    cache = path.parent / "__pycache__"
    if path.suffix != ".py" or cache.is_symlink() or not cache.is_dir():
        return
    compiled = re.compile(re.escape(path.stem) + r"\.[A-Za-z0-9_-]+(?:\.opt-[0-9]+)?\.pyc\Z")
    for entry in cache.iterdir():
        if compiled.match(entry.name) and not entry.is_dir():
            entry.unlink()


def first_symlink(root: Path, relative: str) -> str | None:
    """The first of ``relative``'s leading paths that is a symbolic link under ``root``, if any."""
    parts = relative.split("/")
    for count in range(1, len(parts) + 1):
        leading = "/".join(parts[:count])
        if (root / leading).is_symlink():
            return leading
    return None


def _as_seen_by_user(error: OSError, staging: Path, shown: Path) -> OSError:
    """``error`` with a path inside the staging folder shown as the same path under ``shown``."""
    def seen(name: Any) -> Any:
        try:
            return str(shown / Path(name).relative_to(staging))
        except (TypeError, ValueError):
            return name

    if error.filename is None:
        return error
    filename, filename2 = seen(error.filename), seen(error.filename2)
    return type(error)(error.errno, error.strerror, filename, None, filename2)
