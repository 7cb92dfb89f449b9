"""The output folder is derive's own: symbolic links in it are replaced or reported, never
followed; a folder without a valid manifest is refused untouched; user files survive; runs
into one folder take turns under a lock; ``--out`` links and unwritable parents are clear."""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

import derive.output.render
from derive.cli import main
from derive.output.render import MANIFEST, generate, validated_manifest
from tests.conftest import REPO, TWO_LINKS

# The tree's rules do not depend on the robot: two links without inertial data derive in a
# fraction of a second.
ROBOT = str(TWO_LINKS)
NAME = "two_links"
NUMPY_FILE = f"{NAME}/kinematics_numpy.py"


def snapshot(folder: Path) -> dict[str, bytes | str]:
    """Every entry under ``folder``: file bytes, or ``-> target`` for a link (never followed)."""
    entries: dict[str, bytes | str] = {}
    for root, folders, files in os.walk(folder):
        for name in folders + files:
            path = Path(root) / name
            relative = path.relative_to(folder).as_posix()
            if path.is_symlink():
                entries[relative] = "-> " + os.readlink(path)
            elif path.is_file():
                entries[relative] = path.read_bytes()
    return entries


@pytest.fixture(scope="module")
def fresh_tree(tmp_path_factory) -> Path:
    """A derive output folder holding the test robot, generated once for the module."""
    out = tmp_path_factory.mktemp("fresh") / "generated"
    generate(ROBOT, out)
    return out


@pytest.fixture
def out(fresh_tree, tmp_path) -> Path:
    """A private copy of :func:`fresh_tree`, with one file marked as stale."""
    copy = tmp_path / "generated"
    shutil.copytree(fresh_tree, copy)
    module = copy / NUMPY_FILE
    module.write_text(module.read_text() + "# stale\n")
    return copy


@pytest.fixture
def victim(tmp_path) -> Path:
    """A folder outside the output tree that nothing may write into, with one file."""
    folder = tmp_path / "victim"
    folder.mkdir()
    (folder / "bashrc").write_text("export SAFE=1\n")
    return folder


def run_generate(*arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "derive", "generate", *arguments],
                          capture_output=True, text=True, timeout=120, cwd=REPO)


# -- symbolic links inside the tree ------------------------------------------------------


def test_a_linked_manifest_is_refused_and_its_target_untouched(out, victim, capsys):
    (out / MANIFEST).unlink()
    (out / MANIFEST).symlink_to(victim / "bashrc")
    before = snapshot(out)
    for check in ([], ["--check"]):
        assert main(["generate", ROBOT, *check, "--out", str(out)]) == 2
        captured = capsys.readouterr()
        assert "not a derive output folder (its MANIFEST.json is a symbolic link)" in captured.err
        assert "SAFE" not in captured.out + captured.err
    assert snapshot(victim) == {"bashrc": b"export SAFE=1\n"}
    assert snapshot(out) == before


def test_a_linked_robot_folder_is_replaced_not_written_through(out, victim):
    shutil.rmtree(out / NAME)
    (out / NAME).symlink_to(victim, target_is_directory=True)
    generate(ROBOT, out)
    assert snapshot(victim) == {"bashrc": b"export SAFE=1\n"}
    assert not (out / NAME).is_symlink() and (out / NUMPY_FILE).is_file()
    assert "# stale" not in (out / NUMPY_FILE).read_text()


def test_linked_files_are_replaced_not_written_through(out, victim):
    for name in ("kinematics_numpy.py", "__init__.py"):
        (out / NAME / name).unlink()
        (out / NAME / name).symlink_to(victim / "bashrc")
    (out / "__init__.py").unlink()
    (out / "__init__.py").symlink_to(victim / "bashrc")
    generate(ROBOT, out)
    assert snapshot(victim) == {"bashrc": b"export SAFE=1\n"}
    for path in (out / NUMPY_FILE, out / NAME / "__init__.py", out / "__init__.py"):
        assert not path.is_symlink() and "DO NOT EDIT" in path.read_text()


def test_check_reports_links_and_never_prints_their_targets(out, tmp_path, capsys):
    secret = tmp_path / "secret.txt"
    secret.write_text("TOKEN=hunter2\n")
    (out / NUMPY_FILE).unlink()
    (out / NUMPY_FILE).symlink_to(secret)
    (out / NAME / "equations.tex").unlink()
    (out / NAME / "equations.tex").symlink_to("/proc/self/environ")
    os.environ["DERIVE_TEST_SECRET"] = "environ-secret"
    try:
        assert main(["generate", ROBOT, "--check", "--out", str(out)]) == 1
    finally:
        del os.environ["DERIVE_TEST_SECRET"]
    captured = capsys.readouterr()
    assert "hunter2" not in captured.out + captured.err
    assert "environ-secret" not in captured.out + captured.err
    assert f"symlink: {out / NUMPY_FILE}" in captured.out.splitlines()
    assert f"symlink: {out / NAME / 'equations.tex'}" in captured.out.splitlines()


def test_check_reports_a_linked_robot_folder_once_and_lists_nothing_in_it(out, victim, capsys):
    (victim / "kinematics_numpy.py").write_text("SECRET_IN_FOLDER\n")
    shutil.rmtree(out / NAME)
    (out / NAME).symlink_to(victim, target_is_directory=True)
    assert main(["generate", ROBOT, "--check", "--out", str(out)]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines.count(f"symlink: {out / NAME}") == 1
    assert not any("SECRET_IN_FOLDER" in line or "bashrc" in line for line in lines)


def test_check_refuses_to_read_a_fifo(out, capsys):
    (out / NUMPY_FILE).unlink()
    os.mkfifo(out / NUMPY_FILE)
    assert main(["generate", ROBOT, "--check", "--out", str(out)]) == 1  # returns: no blocking read
    problem = f"not a regular file: {out / NUMPY_FILE} (a FIFO (named pipe))"
    assert problem in capsys.readouterr().out


# -- the manifest decides what is derive's -----------------------------------------------


FORGED_MANIFESTS = {
    "not_json": "not json",
    "robots_list": '{"robots": [1, 2]}',
    "string": '"ab"',
    "files_list": '{"files": [1]}',
    "deep_nesting": "[" * 100_000,
    "parent_path": None,  # filled in from a valid manifest below
    "absolute_path": None,
    "other_robots_folder": None,
    "bad_digest": None,
    "bad_robot_name": None,
}


def forged(valid: dict, case: str) -> str:
    """A manifest that is valid JSON but breaks one rule of the schema."""
    document = json.loads(json.dumps(valid))
    files = document["robots"][NAME]["files"]
    digest = next(iter(files.values()))
    if case == "parent_path":
        files[f"{NAME}/../notes.txt"] = digest
    elif case == "absolute_path":
        files["/etc/passwd"] = digest
    elif case == "other_robots_folder":
        files["mine/notes.txt"] = digest
    elif case == "bad_digest":
        files[NUMPY_FILE] = "0" * 63
    else:
        document["robots"]["../up"] = document["robots"].pop(NAME)
    return json.dumps(document)


@pytest.mark.parametrize("case", FORGED_MANIFESTS)
def test_a_forged_manifest_makes_a_foreign_folder_nothing_is_deleted(out, case, capsys):
    valid = json.loads((out / MANIFEST).read_text())
    (out / MANIFEST).write_text(FORGED_MANIFESTS[case] or forged(valid, case))
    (out / NAME / "notes.txt").write_text("my notes")
    (out / "mine").mkdir()
    (out / "mine" / "notes.txt").write_text("more notes")
    (out / "__pycache__").mkdir()
    (out / "__pycache__" / "tool.cpython-311.pyc").write_bytes(b"\0pyc")
    before = snapshot(out)
    for check in ([], ["--check"]):
        assert main(["generate", ROBOT, *check, "--out", str(out)]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and "not a derive output folder" in lines[0], lines
    assert snapshot(out) == before


def test_the_validator_accepts_what_derive_writes(out):
    document = json.loads((out / MANIFEST).read_text())
    assert validated_manifest(document) is document


def test_user_files_and_their_bytecode_survive_regeneration(out):
    cache = out / NAME / "__pycache__"
    cache.mkdir()
    (cache / "kinematics_numpy.cpython-311.pyc").write_bytes(b"stale derive bytecode")
    (cache / "notes_tool.cpython-311.pyc").write_bytes(b"user bytecode")
    (out / NAME / "notes.txt").write_text("my notes")
    (out / "mine" / "__pycache__").mkdir(parents=True)
    (out / "mine" / "__pycache__" / "x.cpython-311.pyc").write_bytes(b"user bytecode")
    generate(ROBOT, out)
    assert (out / NAME / "notes.txt").read_text() == "my notes"
    assert (cache / "notes_tool.cpython-311.pyc").read_bytes() == b"user bytecode"
    assert (out / "mine" / "__pycache__" / "x.cpython-311.pyc").read_bytes() == b"user bytecode"
    assert not (cache / "kinematics_numpy.cpython-311.pyc").exists()
    assert "# stale" not in (out / NUMPY_FILE).read_text()


def test_a_user_file_held_open_keeps_receiving_writes_after_the_swap(out):
    # `derive generate ... | tee gen/run.log`: tee writes to the file it opened before the swap.
    with open(out / "run.log", "a", encoding="utf-8") as log:
        log.write("before\n")
        log.flush()
        generate(ROBOT, out)
        log.write("after\n")
    assert (out / "run.log").read_text() == "before\nafter\n"


def test_derive_files_are_new_files_never_written_through_a_carried_link(out):
    # The old tree's files reach the staging folder as hard links: derive must replace its
    # own files there, never write into them, or the old tree would change before the swap.
    with open(out / NUMPY_FILE, encoding="utf-8") as before:
        generate(ROBOT, out)
        assert before.read().endswith("# stale\n")
    assert "# stale" not in (out / NUMPY_FILE).read_text()


def test_only_listed_files_are_removed(out):
    manifest = json.loads((out / MANIFEST).read_text())
    (out / NAME / "old_target.py").write_text("written by derive once")
    manifest["robots"][NAME]["files"][f"{NAME}/old_target.py"] = "0" * 64
    (out / MANIFEST).write_text(json.dumps(manifest))
    (out / NAME / "unlisted.py").write_text("the user's")
    generate(ROBOT, out)
    assert not (out / NAME / "old_target.py").exists()
    assert (out / NAME / "unlisted.py").read_text() == "the user's"
    assert f"{NAME}/old_target.py" not in (out / MANIFEST).read_text()


def test_a_user_file_where_derive_would_write_is_refused(out, capsys):
    (out / "spong_scara").mkdir()
    (out / "spong_scara" / "kinematics_numpy.py").write_text("the user's own module")
    before = snapshot(out)
    assert main(["generate", "spong_scara", "--out", str(out)]) == 2
    error = capsys.readouterr().err
    path = out / "spong_scara" / "kinematics_numpy.py"
    assert f"{path}: the file exists but {MANIFEST} does not list it" in error
    assert snapshot(out) == before


# -- --out itself -------------------------------------------------------------------------


def test_out_as_a_link_to_a_folder_writes_into_the_folder_and_keeps_the_link(out, tmp_path):
    link = tmp_path / "linkout"
    link.symlink_to(out, target_is_directory=True)
    result = run_generate(ROBOT, "--out", str(link))
    assert result.returncode == 0, result.stderr
    assert f"(a link to {out})" in result.stdout
    assert link.is_symlink() and os.readlink(link) == str(out)
    assert "# stale" not in (out / NUMPY_FILE).read_text()
    assert sorted(path.name for path in tmp_path.iterdir()) == ["generated", "linkout"]


def test_out_as_a_dangling_link_is_refused(tmp_path, capsys):
    link = tmp_path / "linkout"
    link.symlink_to(tmp_path / "nowhere")
    assert main(["generate", ROBOT, "--out", str(link)]) == 2
    assert "a symbolic link to" in capsys.readouterr().err
    assert sorted(path.name for path in tmp_path.iterdir()) == ["linkout"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_parent_is_reported_with_the_users_path(tmp_path, capsys):
    parent = tmp_path / "read_only"
    parent.mkdir(mode=0o555)
    try:
        assert main(["generate", ROBOT, "--out", str(parent / "generated")]) == 2
    finally:
        parent.chmod(0o755)
    error = capsys.readouterr().err
    assert f"{parent / 'generated'}: cannot write the output folder" in error
    assert f"{parent} is not writable" in error and "staging" not in error


def test_an_unwritable_parent_is_reported_without_the_staging_path(tmp_path, monkeypatch, capsys):
    """The same message where the tests run as root: the staging folder cannot be created."""
    def refused(*arguments, dir, prefix, **keywords):
        raise PermissionError(13, "Permission denied", f"{dir}/{prefix}abc123")

    monkeypatch.setattr(derive.output.tree.tempfile, "mkdtemp", refused)
    assert main(["generate", ROBOT, "--out", str(tmp_path / "generated")]) == 2
    error = capsys.readouterr().err
    assert f"{tmp_path / 'generated'}: cannot write the output folder" in error
    assert f"{tmp_path} is not writable" in error and "staging" not in error


# -- concurrent runs ----------------------------------------------------------------------


def wait_for(path: Path, text: str, seconds: float = 60) -> None:
    deadline = time.monotonic() + seconds
    while text not in path.read_text():
        assert time.monotonic() < deadline, f"{path.name} never said {text!r}: {path.read_text()}"
        time.sleep(0.05)


def test_concurrent_runs_take_turns_and_keep_both_robots(tmp_path):
    """Two runs wait on the lock this test holds, then run together: neither loses a robot."""
    out = tmp_path / "generated"
    holder = os.open(tmp_path, os.O_RDONLY | os.O_DIRECTORY)
    fcntl.flock(holder, fcntl.LOCK_EX)
    second = tmp_path / "other_links.toml"  # a second robot, as small as the first
    second.write_text(Path(ROBOT).read_text().replace('name = "two_links"', 'name = "other_links"'))
    logs, processes = [], []
    try:
        for name, robot in ((NAME, ROBOT), ("other_links", str(second))):
            log = tmp_path / f"{name}.log"
            with log.open("w") as stream:
                processes.append(subprocess.Popen(
                    [sys.executable, "-m", "derive", "generate", robot, "--out", str(out)],
                    stdout=stream, stderr=subprocess.STDOUT, cwd=REPO,
                    env={**os.environ, "PYTHONUNBUFFERED": "1"}))
            logs.append(log)
        for log in logs:
            wait_for(log, "waiting for another derive run")
        assert not out.exists(), "a run wrote while the lock was held"
    finally:
        os.close(holder)
    assert [process.wait(timeout=60) for process in processes] == [0, 0]
    manifest = json.loads((out / MANIFEST).read_text())
    assert sorted(manifest["robots"]) == ["other_links", NAME]
    assert (out / NAME / "kinematics_numpy.py").is_file()
    assert (out / "other_links" / "kinematics_numpy.py").is_file()
    assert sorted(path.name for path in tmp_path.iterdir()) == [
        "generated", "other_links.log", "other_links.toml", f"{NAME}.log"]
