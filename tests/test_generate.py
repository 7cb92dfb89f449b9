"""Generation: the committed generated/ is what a fresh run writes, byte for byte, under any
hash seed; ``--check`` detects a stale tree; the CLI's exit codes and messages."""

from __future__ import annotations

import filecmp
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from derive.cli import main
from tests.conftest import REPO

COMMITTED = REPO / "generated"


def tree(folder: Path) -> dict[str, bytes]:
    return {
        path.relative_to(folder).as_posix(): path.read_bytes()
        for path in sorted(folder.rglob("*"))
        if path.is_file() and "__pycache__" not in path.parts
    }


def run_derive(*arguments: str, cwd: Path, hash_seed: str = "0") -> subprocess.CompletedProcess:
    environment = {**os.environ, "PYTHONHASHSEED": hash_seed}
    return subprocess.run(
        [sys.executable, "-m", "derive", *arguments],
        cwd=cwd, env=environment, capture_output=True, text=True, timeout=600,
    )


def test_fresh_generation_equals_the_committed_tree(tmp_path):
    result = run_derive("generate", "--out", str(tmp_path / "fresh"), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert tree(tmp_path / "fresh") == tree(COMMITTED)


def test_generation_is_identical_under_different_hash_seeds(tmp_path):
    for seed in ("1", "4242"):
        result = run_derive("generate", "--out", str(tmp_path / seed), cwd=tmp_path, hash_seed=seed)
        assert result.returncode == 0, result.stderr
    assert tree(tmp_path / "1") == tree(tmp_path / "4242")


def test_check_passes_on_the_committed_tree(capsys):
    assert main(["generate", "--check", "--out", str(COMMITTED)]) == 0
    assert "up to date" in capsys.readouterr().out


def test_check_fails_with_a_diff_on_a_hand_edited_file(tmp_path, capsys):
    copy = tmp_path / "generated"
    shutil.copytree(COMMITTED, copy)
    module = copy / "denso_hsr" / "kinematics_numpy.py"
    module.write_text(module.read_text().replace("205.0", "206.0", 1))
    before = tree(copy)
    assert main(["generate", "--check", "--out", str(copy)]) == 1
    captured = capsys.readouterr()
    assert "-" in captured.out and "206.0" in captured.out and "205.0" in captured.out
    assert "stale" in captured.err
    assert tree(copy) == before, "--check must not write"


def test_check_reports_missing_and_unexpected_files(tmp_path, capsys):
    copy = tmp_path / "generated"
    shutil.copytree(COMMITTED, copy)
    (copy / "denso_hsr" / "__init__.py").unlink()
    (copy / "denso_hsr" / "leftover.py").write_text("")
    assert main(["generate", "--check", "--out", str(copy)]) == 1
    out = capsys.readouterr().out
    assert "missing:" in out and "unexpected:" in out and "leftover.py" in out


def test_generate_one_robot_from_an_unrelated_folder(tmp_path):
    result = run_derive("generate", "denso_hsr", "--out", "X", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "denso_hsr: 4 DOF" in result.stdout
    assert filecmp.cmp(tmp_path / "X/denso_hsr/kinematics_numpy.py",
                       COMMITTED / "denso_hsr/kinematics_numpy.py", shallow=False)


@pytest.mark.parametrize(
    "arguments, fragment",
    [
        (["generate", "no_such_robot"], "no built-in robot and no file of that name"),
        (["generate", "missing/file.toml"], "cannot read the robot file"),
        (["show", "no_such_robot"], "built-in robots: denso_hsr"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, arguments, fragment):
    result = run_derive(*arguments, cwd=tmp_path)
    assert result.returncode == 2
    assert fragment in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "generated").exists()


def test_usage_error_exits_2(tmp_path):
    assert run_derive("frobnicate", cwd=tmp_path).returncode == 2


def test_show_prints_the_dh_table(capsys):
    assert main(["show", "denso_hsr"]) == 0
    out = capsys.readouterr().out
    assert "theta [deg]" in out and "alpha [deg]" in out
    rows = {line.split()[1]: line.split() for line in out.splitlines() if line[:1].isdigit()}
    assert rows["phi"][2:7] == ["revolute", "phi", "146", "205", "0"]
    assert rows["theta"][2:7] == ["revolute", "theta", "-41", "275", "180"]
    assert rows["d1"][2:7] == ["prismatic", "0", "d1", "0", "0"]
    assert "rows [v; omega]" in out
