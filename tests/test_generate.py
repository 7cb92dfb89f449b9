"""Generation: the committed generated/ is what a fresh run writes, byte for byte, under any
hash seed; ``--check`` detects a stale tree; the destination is checked before deriving; the
headers' Regenerate command reproduces the file; the CLI's options (``--version``, ``list``,
``-o``, ``--quiet``), progress, name resolution with suggestions, exit codes and messages."""

from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import derive
import derive.output.render
from derive.cli import main
from derive.model.robot import builtin_robot_names, load_robot
from tests.conftest import REPO, TWO_LINKS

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


@pytest.mark.exhaustive
def test_fresh_generation_equals_the_committed_tree(tmp_path):
    result = run_derive("generate", cwd=tmp_path)  # into ./generated, as the headers say
    assert result.returncode == 0, result.stderr
    assert tree(tmp_path / "generated") == tree(COMMITTED)


@pytest.mark.exhaustive
def test_generation_is_identical_under_different_hash_seeds(tmp_path):
    for seed in ("1", "4242"):
        (tmp_path / seed).mkdir()
        result = run_derive("generate", cwd=tmp_path / seed, hash_seed=seed)
        assert result.returncode == 0, result.stderr
    assert tree(tmp_path / "1" / "generated") == tree(tmp_path / "4242" / "generated")


def test_one_robot_under_another_hash_seed_equals_the_committed_files(tmp_path):
    """The fast representative of the two exhaustive tests above (every built-in robot): one
    run under a fixed hash seed equals the committed files, which ``derive generate --check``
    (CI, under Python's random hash seed) and the in-process tests here also equal."""
    result = run_derive("generate", "denso_hsr", "--quiet", cwd=tmp_path, hash_seed="4242")
    assert result.returncode == 0, result.stderr
    assert tree(tmp_path / "generated" / "denso_hsr") == tree(COMMITTED / "denso_hsr")


@pytest.mark.exhaustive
def test_check_passes_on_the_committed_tree(capsys, monkeypatch):
    monkeypatch.chdir(REPO)  # the headers' command writes ./generated from the checkout
    assert main(["generate", "--check", "--out", str(COMMITTED)]) == 0
    assert "up to date" in capsys.readouterr().out


def test_check_passes_on_one_committed_robot(capsys, monkeypatch):
    monkeypatch.chdir(REPO)
    assert main(["generate", "planar_2r", "--check", "--quiet"]) == 0
    assert "up to date" in capsys.readouterr().out


def test_check_fails_with_a_diff_on_a_hand_edited_file(tmp_path, capsys, monkeypatch):
    copy = tmp_path / "generated"
    shutil.copytree(COMMITTED, copy)
    module = copy / "denso_hsr" / "kinematics_numpy.py"
    module.write_text(module.read_text().replace("205.0", "206.0", 1))
    before = tree(copy)
    monkeypatch.chdir(tmp_path)  # --out generated: the committed headers
    assert main(["generate", "denso_hsr", "--check", "--out", "generated"]) == 1
    captured = capsys.readouterr()
    assert "-" in captured.out and "206.0" in captured.out and "205.0" in captured.out
    assert "stale" in captured.err
    assert tree(copy) == before, "--check must not write"


def test_check_reports_missing_and_unexpected_files(tmp_path, capsys, monkeypatch):
    copy = tmp_path / "generated"
    shutil.copytree(COMMITTED, copy)
    (copy / "denso_hsr" / "__init__.py").unlink()
    manifest = json.loads((copy / "MANIFEST.json").read_text())
    manifest["robots"]["denso_hsr"]["files"]["denso_hsr/leftover.py"] = "0" * 64
    (copy / "MANIFEST.json").write_text(json.dumps(manifest))
    (copy / "denso_hsr" / "leftover.py").write_text("")  # derive's, no longer written
    (copy / "denso_hsr" / "notes.txt").write_text("")  # the user's
    monkeypatch.chdir(tmp_path)
    assert main(["generate", "denso_hsr", "--check", "--out", "generated"]) == 1
    captured = capsys.readouterr()
    assert "missing: generated/denso_hsr/__init__.py" in captured.out
    assert "unexpected: generated/denso_hsr/leftover.py" in captured.out
    assert "notes.txt" not in captured.out
    assert "derive: note: not derive's, so left alone and not compared: " \
           "generated/denso_hsr/notes.txt\n" in captured.err


def test_generate_one_robot_from_an_unrelated_folder(tmp_path):
    result = run_derive("generate", "denso_hsr", "--out", "X", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "denso_hsr: 4 DOF" in result.stdout
    committed = (COMMITTED / "denso_hsr/kinematics_numpy.py").read_text()
    assert (tmp_path / "X/denso_hsr/kinematics_numpy.py").read_text() == committed.replace(
        "# Regenerate: derive generate denso_hsr\n", "# Regenerate: derive generate denso_hsr --out X\n", 1)


@pytest.mark.parametrize(
    "arguments, fragment",
    [
        (["generate", "no_such_robot"], "no built-in robot and no file of that name"),
        (["generate", "missing/file.toml"], "missing/file.toml: no built-in robot and no file"),
        (["show", "no_such_robot"], "built-in robots: denso_hsr"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, monkeypatch, capsys, arguments, fragment):
    monkeypatch.chdir(tmp_path)
    assert main(arguments) == 2  # an exception escaping main would fail the test here
    error = capsys.readouterr().err
    assert fragment in error and len(error.strip().splitlines()) == 1
    assert not (tmp_path / "generated").exists()


def test_usage_error_exits_2(tmp_path):
    assert run_derive("frobnicate", cwd=tmp_path).returncode == 2  # argparse, in a real process


def test_show_prints_the_dh_table(capsys):
    assert main(["show", "denso_hsr"]) == 0
    out = capsys.readouterr().out
    assert "theta [deg]" in out and "alpha [deg]" in out
    rows = {line.split()[1]: line.split() for line in out.splitlines() if line[:1].isdigit()}
    assert rows["phi"][2:7] == ["revolute", "phi", "146", "205", "0"]
    assert rows["theta"][2:7] == ["revolute", "theta", "-41", "275", "180"]
    assert rows["d1"][2:7] == ["prismatic", "0", "d1", "0", "0"]
    assert "rows [v; omega]" in out


# -- the destination is checked before anything is derived ------------------------------------


def refuse_to_derive(monkeypatch):
    def derive_nothing(*arguments, **options):
        raise AssertionError("derived before the destination was checked")
    monkeypatch.setattr(derive.output.render, "render_robot", derive_nothing)


def test_a_users_file_where_derive_writes_is_refused_before_deriving(tmp_path, monkeypatch, capsys):
    out = tmp_path / "generated"
    assert main(["generate", "planar_2r", "-o", str(out), "--quiet"]) == 0
    user_file = out / "denso_hsr" / "kinematics_numpy.py"
    user_file.parent.mkdir()
    user_file.write_text("mine")
    before = tree(out)
    capsys.readouterr()
    refuse_to_derive(monkeypatch)
    assert main(["generate", "denso_hsr", "-o", str(out)]) == 2
    captured = capsys.readouterr()
    assert "MANIFEST.json does not list it" in captured.err and "nothing was derived" in captured.err
    assert "deriving kinematics" not in captured.err and captured.out == ""
    assert tree(out) == before


def test_a_foreign_folder_is_refused_before_deriving(tmp_path, monkeypatch, capsys):
    (tmp_path / "generated").mkdir()
    (tmp_path / "generated" / "thesis.txt").write_text("mine")
    monkeypatch.chdir(tmp_path)
    refuse_to_derive(monkeypatch)
    assert main(["generate", "panda"]) == 2
    assert "not a derive output folder" in capsys.readouterr().err


# -- the header's command reproduces the file ---------------------------------------------


def regenerate_command(path: Path) -> list[str]:
    (line,) = [line for line in path.read_text().splitlines()[:8] if "Regenerate: " in line]
    return shlex.split(line.split("Regenerate: ", 1)[1])


@pytest.mark.parametrize("out, targets", [
    ("X", []), ("outside", []), ("generated", []), ("build", ["--targets", "casadi-c"])])
def test_the_headers_command_rewrites_the_same_file(tmp_path, monkeypatch, out, targets):
    """A robot file given by its path (the built-ins' names: the committed headers, below and
    in test_generate_one_robot_from_an_unrelated_folder); two links without inertial data."""
    work, elsewhere = tmp_path / "work", tmp_path / "elsewhere"
    work.mkdir()
    shutil.copy(TWO_LINKS, work / "two_links.toml")
    monkeypatch.chdir(work)
    target = elsewhere / "x" if out == "outside" else work / out  # outside: an absolute --out
    option = str(target) if out == "outside" else out
    assert main(["generate", "two_links.toml", "-o", option, "--quiet", *targets]) == 0
    name = "kinematics_casadi.c" if targets else "kinematics_numpy.py"
    written = (target / "two_links" / name).read_bytes()
    command = regenerate_command(target / "two_links" / name)
    assert command[:3] == ["derive", "generate", "two_links.toml"]
    assert ("--out" in command) == (out != "generated")
    assert ("--targets" in command) == bool(targets)
    shutil.rmtree(target)
    assert main([*command[1:], "--quiet"]) == 0
    assert (target / "two_links" / name).read_bytes() == written


def test_the_committed_headers_name_the_default_folder():
    assert regenerate_command(COMMITTED / "denso_hsr" / "kinematics_numpy.py") == [
        "derive", "generate", "denso_hsr"]


# -- options, listing, names ---------------------------------------------------------------


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"derive {derive.__version__}"


def test_list_names_every_builtin_robot_with_its_dof(capsys):
    assert main(["list"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()]
    assert rows[0][:4] == ["name", "DOF", "convention", "dynamics"]
    assert [row[0] for row in rows[1:]] == list(builtin_robot_names())
    for row in rows[1:]:
        robot = load_robot(row[0])
        assert row[1:3] == [str(robot.dof), robot.convention.value]


def test_help_names_the_builtin_robots(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert all(name in out for name in builtin_robot_names()) and "derive list" in out


@pytest.mark.parametrize("command", [["show"], ["generate"], ["study"], ["verify"], ["export-urdf"]])
@pytest.mark.parametrize("name, suggestion", [("Puma560", "puma560"), ("denso_hsr.toml", "denso_hsr"),
                                              ("ur5 ", "ur5"), ("pumaa560", "puma560")])
def test_every_command_resolves_names_alike_and_suggests_the_closest(command, name, suggestion, capsys):
    assert main([*command, name]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1
    assert "no built-in robot and no file of that name" in lines[0]
    assert f"did you mean {suggestion}?" in lines[0]


def test_a_file_of_a_builtins_name_is_still_a_path(tmp_path, monkeypatch, capsys):
    (tmp_path / "denso_hsr.toml").write_text((REPO / "derive/robots/planar_2r.toml").read_text())
    monkeypatch.chdir(tmp_path)
    assert main(["show", "denso_hsr.toml"]) == 0
    assert "Robot: planar_2r" in capsys.readouterr().out


def test_show_says_row_and_rows_and_gives_limit_units(tmp_path, capsys):
    one_row = tmp_path / "one.toml"
    one_row.write_text('name = "one"\ntitle = "One"\nconvention = "standard"\nangle_unit = "deg"\n'
                       'length_unit = "mm"\n[[joints]]\nname = "q1"\ntype = "prismatic"\n'
                       'theta = 0\na = 0\nalpha = 0\nlimits = [0, 150]\n')
    assert main(["show", str(one_row)]) == 0
    out = capsys.readouterr().out
    assert "; 1 row, 1 DOF" in out and "[0, 150] mm" in out
    assert main(["show", "ur5"]) == 0
    out = capsys.readouterr().out
    assert "; 6 rows, 6 DOF" in out and "[-360, 360] deg" in out


def test_show_help_has_a_description(capsys):
    with pytest.raises(SystemExit):
        main(["show", "--help"])
    assert "showdetails" in capsys.readouterr().out


def test_progress_goes_to_stderr_per_robot_and_stage_and_quiet_turns_it_off(tmp_path, capsys):
    assert main(["generate", "planar_2r", "-o", str(tmp_path / "a")]) == 0
    captured = capsys.readouterr()
    assert [line for line in captured.err.splitlines() if line.startswith("planar_2r: ")] == [
        "planar_2r: deriving kinematics (2 DOF)...", "planar_2r: deriving dynamics...",
        "planar_2r: deriving the regressor and the base parameters...",
        "planar_2r: preparing the routines (common subexpressions)...",
        "planar_2r: rendering numpy...", "planar_2r: rendering casadi...",
        "planar_2r: rendering latex..."]
    assert "deriving" not in captured.out
    assert main(["generate", "planar_2r", "-o", str(tmp_path / "b"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


SHELL_LINK_NAME = "tip;touch pwned_by_tip"
SHELL_URDF = f"""<robot name="shell_names">
  <link name="base"/>
  <link name="upper"/>
  <link name="{SHELL_LINK_NAME}"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="upper"/><child link="{SHELL_LINK_NAME}"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""


@pytest.mark.parametrize("case", ["path", "tip"])
def test_the_headers_command_is_shell_quoted(tmp_path, monkeypatch, case):
    """A robot path ``a $(touch pwned); b.toml`` or a tip link ``tip;touch pwned_by_tip`` is
    written so that pasting the command runs derive with exactly those words, nothing else."""
    monkeypatch.chdir(tmp_path)
    if case == "path":
        robot = "a $(touch pwned); b.toml"
        shutil.copy(TWO_LINKS, tmp_path / robot)
        options: list[str] = []
    else:
        robot = "shell.urdf"
        (tmp_path / robot).write_text(SHELL_URDF)
        options = ["--tip", SHELL_LINK_NAME]
    assert main(["generate", robot, *options, "-o", "gen", "--quiet"]) == 0
    folder = next(path for path in (tmp_path / "gen").iterdir() if path.is_dir())
    for file in sorted(folder.iterdir()):
        assert regenerate_command(file)[2:] == [robot, *options, "--out", "gen"], file.name
    (line,) = [line for line in (folder / "kinematics_numpy.py").read_text().splitlines()[:8]
               if "Regenerate: " in line]
    pasted = line.split("Regenerate: derive ", 1)[1]
    subprocess.run(["bash", "-c", f"true {pasted}"], check=True, cwd=tmp_path)
    assert not list(tmp_path.glob("pwned*"))


def test_base_or_tip_without_a_robot_is_refused_even_when_empty(capsys):
    assert main(["generate", "--base", ""]) == 2
    assert "--base and --tip choose the chain of a URDF" in capsys.readouterr().err


def test_error_messages_escape_control_characters(tmp_path, capsys):
    out = tmp_path / "gen\x1b[2J\rX"
    out.write_text("a file, not a folder")
    assert main(["generate", str(TWO_LINKS), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\r" not in err
    assert "gen\\x1b[2J\\rX: expected an output folder, found a file" in err
