"""The compiled cache is private and checked before anything is loaded from it (issue 12).

A library planted in the cache under the name derive computes (it is public: a hash of the
robot file and derive's code) must never be loaded unless it is the user's, writable by
nobody else and matches the sha256 recorded when derive built it. The planted libraries here
are tiny C files whose constructor writes a marker file: if the marker exists, the loader ran
foreign code. Also: cached libraries load without a compiler, an unwritable cache falls back
to a private temporary folder with a warning, and the path handed to the loader is absolute.
"""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

import derive.compiled.functions
from derive.compiled.functions import (
    LIBRARY_SUFFIX,
    CacheError,
    CompilerError,
    compile_casadi_c,
    compiled_functions,
    load_compiled,
)
from derive.model.robot import load_robot
from tests.conftest import TWO_LINKS

HAVE_COMPILER = bool(shutil.which("cc") or shutil.which("gcc"))
pytestmark = pytest.mark.skipif(
    not HAVE_COMPILER and os.environ.get("CI") != "true",
    reason="no C compiler (cc or gcc) on PATH",
)
# The cache's checks do not depend on the robot: the smallest library derive builds (two 1 m
# links, no inertial data) keeps each build under a second.
ROBOT = str(TWO_LINKS)
ROBOT_NAME = "two_links"
IS_ROOT = os.getuid() == 0
OTHER_UID = 54321


def library_name() -> str:
    return f"{ROBOT_NAME}-{derive.compiled.functions._cache_key(load_robot(ROBOT))[:24]}{LIBRARY_SUFFIX}"


def hash_file(library: Path) -> Path:
    return library.with_name(f".{library.name}.sha256")


def sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    """A cache folder holding the robot's library, built by derive."""
    folder = tmp_path_factory.mktemp("cache") / "derive"
    compiled_functions(ROBOT, folder)
    return folder


@pytest.fixture
def cache(built, tmp_path) -> Path:
    """A private copy of the built cache to tamper with."""
    folder = tmp_path / "cache"
    shutil.copytree(built, folder)
    return folder


@pytest.fixture(scope="module")
def evil(tmp_path_factory) -> tuple[Path, Path]:
    """(a shared library whose constructor creates the marker file, the marker's path)."""
    folder = tmp_path_factory.mktemp("evil")
    marker = folder / "constructor-ran"
    source = folder / "evil.c"
    source.write_text(textwrap.dedent(f"""\
        #include <stdio.h>
        __attribute__((constructor)) static void planted(void) {{
            FILE *file = fopen("{marker}", "w");
            if (file) {{ fputs("ran\\n", file); fclose(file); }}
        }}
        int planted_symbol(void) {{ return 42; }}
        """))
    library = folder / f"evil{LIBRARY_SUFFIX}"
    compiler = shutil.which("cc") or shutil.which("gcc")
    subprocess.run([compiler, "-shared", "-fPIC", "-o", str(library), str(source)], check=True)
    return library, marker


def plant(evil_library: Path, at: Path, *, record_hash: bool = True) -> None:
    """Put the evil library at ``at`` (mode 0700), its true hash recorded beside it."""
    at.unlink(missing_ok=True)
    shutil.copyfile(evil_library, at)
    os.chmod(at, 0o700)
    if record_hash:
        hash_file(at).write_text(sha256(at) + "\n")
        os.chmod(hash_file(at), 0o600)


def test_a_new_cache_is_private_and_every_library_has_its_hash(tmp_path):
    folder = tmp_path / "new" / "cache"
    compiled = compiled_functions(ROBOT, folder)
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    assert folder.stat().st_uid == os.getuid()
    library = compiled.library
    assert library.is_absolute() and library.parent == folder
    assert stat.S_IMODE(library.stat().st_mode) & 0o077 == 0
    assert hash_file(library).read_text().strip() == sha256(library)
    assert stat.S_IMODE(hash_file(library).stat().st_mode) & 0o022 == 0


@pytest.mark.skipif(not IS_ROOT, reason="giving a file to another user needs root")
def test_a_library_of_another_user_is_refused_and_never_loaded(cache, evil):
    evil_library, marker = evil
    marker.unlink(missing_ok=True)
    target = cache / library_name()
    plant(evil_library, target)
    os.chown(target, OTHER_UID, -1)
    with pytest.raises(CacheError, match=f"belongs to another user \\(uid {OTHER_UID}"):
        compiled_functions(ROBOT, cache)
    assert not marker.exists(), "the planted library's constructor ran"
    assert target.stat().st_uid == OTHER_UID, "refused, not silently replaced"


@pytest.mark.parametrize("mode", [0o720, *(pytest.param(mode, marks=pytest.mark.exhaustive) for mode in (0o702, 0o777))])
def test_a_library_writable_by_others_is_refused_and_never_loaded(cache, evil, mode):
    evil_library, marker = evil
    marker.unlink(missing_ok=True)
    target = cache / library_name()
    plant(evil_library, target)
    os.chmod(target, mode)
    with pytest.raises(CacheError, match="writable by other users"):
        compiled_functions(ROBOT, cache)
    assert not marker.exists()


@pytest.mark.parametrize("record_hash", [pytest.param(True, marks=pytest.mark.exhaustive), False])
def test_a_library_whose_hash_does_not_match_is_rebuilt_not_loaded(cache, evil, record_hash):
    evil_library, marker = evil
    marker.unlink(missing_ok=True)
    target = cache / library_name()
    recorded = hash_file(target).read_text()
    plant(evil_library, target, record_hash=False)
    if record_hash:
        hash_file(target).write_text(recorded)  # the genuine library's hash, not the planted one's
    else:
        hash_file(target).unlink()
    compiled = compiled_functions(ROBOT, cache)
    assert not marker.exists(), "the planted library's constructor ran"
    assert sha256(target) != sha256(evil_library)
    assert hash_file(target).read_text().strip() == sha256(target)
    np.testing.assert_allclose(compiled.forward(np.zeros(2))[:3, 3], [2.0, 0.0, 0.0])


def test_a_symbolic_link_in_the_cache_is_refused(cache, evil):
    evil_library, marker = evil
    marker.unlink(missing_ok=True)
    target = cache / library_name()
    target.unlink()
    target.symlink_to(evil_library)
    hash_file(target).write_text(sha256(evil_library) + "\n")
    with pytest.raises(CacheError, match="symbolic link"):
        compiled_functions(ROBOT, cache)
    assert not marker.exists()


def test_a_forged_hash_file_of_another_user_is_refused(cache):
    if not IS_ROOT:
        pytest.skip("giving a file to another user needs root")
    os.chown(hash_file(cache / library_name()), OTHER_UID, -1)
    with pytest.raises(CacheError, match="belongs to another user"):
        compiled_functions(ROBOT, cache)


def test_a_cache_folder_others_can_write_to_is_refused(cache, monkeypatch):
    os.chmod(cache, 0o777)
    with pytest.raises(CacheError, match=f"{cache} is writable by other users.*DERIVE_CACHE_DIR"):
        compiled_functions(ROBOT, cache)
    os.chmod(cache, 0o700)
    monkeypatch.setenv("DERIVE_CACHE_DIR", str(cache))
    assert compiled_functions(ROBOT).library.parent == cache


@pytest.mark.skipif(not IS_ROOT, reason="giving a folder to another user needs root")
def test_a_cache_folder_of_another_user_is_refused(cache):
    os.chown(cache, OTHER_UID, -1)
    with pytest.raises(CacheError, match="belongs to another user.*DERIVE_CACHE_DIR"):
        compiled_functions(ROBOT, cache)


def test_a_relative_cache_folder_is_made_absolute_and_no_search_path_is_used(evil, tmp_path):
    """DERIVE_CACHE_DIR=. : the loader gets an absolute path, so neither LD_LIBRARY_PATH nor
    CasADi's own search folders (CASADIPATH) can put another library in its place."""
    evil_library, marker = evil
    marker.unlink(missing_ok=True)
    work = tmp_path / "work"
    work.mkdir(mode=0o700)
    script = (
        "import numpy, derive.compiled.functions as c\n"
        f"k = c.compiled_functions({ROBOT!r})\n"
        "assert k.library.is_absolute(), k.library\n"
        "print(k.library)\n"
        "print(k.forward(numpy.zeros(2))[0, 3])\n"
    )

    def run(**environment: str) -> tuple[Path, float]:
        result = subprocess.run([sys.executable, "-c", script], cwd=work, capture_output=True,
                                env={**os.environ, "DERIVE_CACHE_DIR": ".", **environment},
                                text=True, timeout=300)
        assert result.returncode == 0, result.stderr
        path, value = result.stdout.split()
        return Path(path), float(value)

    library, value = run()  # builds ./<name>.so
    assert library.parent == work and value == pytest.approx(2.0)
    search = tmp_path / "search"
    search.mkdir()
    shutil.copyfile(evil_library, search / library.name)  # what a bare name would find
    nested = search / str(library).lstrip("/")  # what CasADi's "<folder>/<path>" would find
    nested.parent.mkdir(parents=True)
    shutil.copyfile(evil_library, nested)
    again, value = run(LD_LIBRARY_PATH=str(search), CASADIPATH=str(search))
    assert again == library and value == pytest.approx(2.0)
    assert not marker.exists(), "a library from a search path was loaded"


def test_a_cached_library_loads_without_a_compiler(cache, monkeypatch):
    monkeypatch.setattr(derive.compiled.functions.shutil, "which", lambda name: None)
    compiled = compiled_functions(ROBOT, cache)
    np.testing.assert_allclose(compiled.forward(np.zeros(2))[:3, 3], [2.0, 0.0, 0.0])
    hash_file(compiled.library).unlink()  # stale now: it must be built, and cannot be
    with pytest.raises(CompilerError, match="no C compiler found"):
        compiled_functions(ROBOT, cache)


def test_an_unwritable_cache_falls_back_to_a_private_temporary_folder(tmp_path, monkeypatch):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    requested = blocker / "cache"
    monkeypatch.setenv("DERIVE_CACHE_DIR", str(requested))
    with pytest.warns(RuntimeWarning, match=f"cannot write the compiled cache {requested}.*"
                      "private temporary folder.*DERIVE_CACHE_DIR"):
        compiled = compiled_functions(ROBOT)
    fallback = compiled.library.parent
    assert fallback != requested and stat.S_IMODE(fallback.stat().st_mode) == 0o700
    np.testing.assert_allclose(compiled.forward(np.zeros(2))[:3, 3], [2.0, 0.0, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the second call reuses the fallback silently
        assert compiled_functions(ROBOT).library == compiled.library


@pytest.mark.exhaustive
def test_a_permission_error_on_the_cache_falls_back_too(tmp_path, monkeypatch):
    requested = tmp_path / "locked"

    mkdir = Path.mkdir

    def refuse(self, *arguments, **keywords):
        if self == requested:
            raise PermissionError(13, "Permission denied", str(self))
        return mkdir(self, *arguments, **keywords)

    monkeypatch.setattr(Path, "mkdir", refuse)
    with pytest.warns(RuntimeWarning, match="Permission denied"):
        compiled = compiled_functions(ROBOT, requested)
    assert not requested.exists() and compiled.library.exists()


# -- compile_casadi_c and load_compiled --------------------------------------------------------

@pytest.fixture(scope="module")
def c_source(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("generated")
    derive.generate([ROBOT], out, targets=["casadi-c"])
    return out / ROBOT_NAME / "kinematics_casadi.c"


@pytest.fixture(scope="module")
def c_library(c_source, tmp_path_factory) -> Path:
    """The C source's library, compiled once by compile_casadi_c, its hash beside it."""
    return compile_casadi_c(c_source, tmp_path_factory.mktemp("c_build"))


@pytest.fixture
def prebuilt(c_library, tmp_path) -> None:
    """The compiled library and its hash copied into ``tmp_path``, so that a test's
    ``compile_casadi_c(c_source, tmp_path)`` finds it there instead of compiling."""
    for path in (c_library, hash_file(c_library)):
        shutil.copy2(path, tmp_path / path.name)


def test_compile_casadi_c_records_the_hash_and_rebuilds_a_tampered_library(c_source, evil, tmp_path):
    evil_library, marker = evil
    marker.unlink(missing_ok=True)
    library = compile_casadi_c(c_source, tmp_path / "build")
    assert library.is_absolute()
    assert hash_file(library).read_text().strip() == sha256(library)
    genuine = sha256(library)
    plant(evil_library, library, record_hash=False)  # the genuine hash stays recorded
    assert compile_casadi_c(c_source, tmp_path / "build") == library
    assert sha256(library) == genuine and not marker.exists()
    forward = load_compiled(library, "forward")
    np.testing.assert_allclose(np.array(forward([0.0, 0.0]))[:3, 3], [2.0, 0.0, 0.0])


@pytest.mark.usefixtures("prebuilt")
def test_load_compiled_refuses_a_library_that_does_not_match_its_hash(c_source, evil, tmp_path):
    evil_library, marker = evil
    marker.unlink(missing_ok=True)
    library = compile_casadi_c(c_source, tmp_path)
    plant(evil_library, library, record_hash=False)
    with pytest.raises(CacheError, match="does not match the sha256"):
        load_compiled(library, "forward")
    os.chmod(library, 0o777)
    with pytest.raises(CacheError, match="writable by other users"):
        load_compiled(library, "forward")
    assert not marker.exists()


@pytest.mark.usefixtures("prebuilt")
def test_load_compiled_takes_a_relative_path_as_absolute(c_source, tmp_path, monkeypatch):
    library = compile_casadi_c(c_source, tmp_path)
    monkeypatch.chdir(tmp_path)
    forward = load_compiled(library.name, "forward")
    np.testing.assert_allclose(np.array(forward([0.0, 0.0]))[:3, 3], [2.0, 0.0, 0.0])
    with pytest.raises(FileNotFoundError):
        load_compiled("missing.so", "forward")


@pytest.mark.skipif(not IS_ROOT, reason="giving a file to another user needs root")
@pytest.mark.usefixtures("prebuilt")
def test_compile_casadi_c_refuses_a_library_of_another_user(c_source, tmp_path):
    library = compile_casadi_c(c_source, tmp_path)
    os.chown(library, OTHER_UID, -1)
    with pytest.raises(CacheError, match="belongs to another user"):
        compile_casadi_c(c_source, tmp_path)
    with pytest.raises(CacheError, match="belongs to another user"):
        load_compiled(library, "forward")
