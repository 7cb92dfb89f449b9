"""A tree of one's own robots: the manifest records each robot's origin (a built-in, or a
file with its --base/--tip/--parametric), so ``derive generate [--check] --out DIR`` without
ROBOT works on exactly the tree's robots from their own sources, and a stale tree's message
names the command that fixes it; files derive did not write (a compiled write-up's .aux,
.log, .pdf) are mentioned, never stale; an earlier derive's manifest still reads."""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest

from derive.cli import main
from derive.output.render import MANIFEST, validated_manifest

# A kinematics-only URDF arm that calls itself ur5, like the built-in it is not.
NAMED_LIKE_A_BUILTIN = """<robot name="ur5">
  <link name="base"/><link name="upper"/><link name="fore"/><link name="tool0"/>
  <joint name="shoulder" type="continuous"><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/></joint>
  <joint name="elbow" type="continuous"><parent link="upper"/><child link="fore"/>
    <origin xyz="{reach} 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="flange" type="fixed"><parent link="fore"/><child link="tool0"/>
    <origin xyz="0.3 0 0"/></joint>
</robot>
"""


@pytest.fixture
def own_tree(tmp_path, monkeypatch, capsys):
    """``gen``: the built-in planar_2r and a URDF robot named ur5 (``arm.urdf --tip tool0``),
    written by two runs, in the current folder ``tmp_path``."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "arm.urdf").write_text(NAMED_LIKE_A_BUILTIN.format(reach=0.5))
    assert main(["generate", "planar_2r", "-o", "gen", "-q"]) == 0
    assert main(["generate", "arm.urdf", "--tip", "tool0", "-o", "gen", "-q"]) == 0
    capsys.readouterr()
    return tmp_path / "gen"


def test_the_manifest_records_each_robots_origin(own_tree):
    robots = json.loads((own_tree / MANIFEST).read_text())["robots"]
    assert robots["planar_2r"]["origin"] == {"builtin": "planar_2r", "parametric": False}
    assert robots["ur5"]["origin"] == {"file": "arm.urdf", "base": None, "tip": "tool0",
                                       "parametric": False}
    assert robots["ur5"]["source"] == "arm.urdf"


def test_check_and_generate_without_robot_use_the_trees_robots_from_their_sources(own_tree, capsys):
    assert main(["generate", "--check", "--out", "gen"]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip() == "gen is up to date"
    # Exactly the tree's two robots were derived, the ur5 from the URDF (2 DOF), no built-in ur5.
    derived = [line for line in captured.err.splitlines() if "derived and rendered" in line]
    assert [line.split(",")[0] for line in derived] == ["planar_2r: 2 DOF", "ur5: 2 DOF"]

    (own_tree.parent / "arm.urdf").write_text(NAMED_LIKE_A_BUILTIN.format(reach=0.6))
    assert main(["generate", "--check", "--out", "gen", "-q"]) == 1
    captured = capsys.readouterr()
    assert "gen/planar_2r" not in captured.out  # the built-in is untouched
    assert captured.err.splitlines()[-1].endswith(
        "run 'derive generate --out gen' to update it")
    assert main(["generate", "--out", "gen", "-q"]) == 0
    numpy_module = (own_tree / "ur5" / "kinematics_numpy.py").read_text()
    assert "# Regenerate: derive generate arm.urdf --tip tool0 --out gen\n" in numpy_module
    assert "0.6" in numpy_module
    assert main(["generate", "--check", "--out", "gen", "-q"]) == 0


def test_a_stale_message_names_the_robots_and_options_checked(own_tree, capsys):
    (own_tree.parent / "arm.urdf").write_text(NAMED_LIKE_A_BUILTIN.format(reach=0.6))
    assert main(["generate", "arm.urdf", "--tip", "tool0", "--check", "--out", "gen", "-q"]) == 1
    assert capsys.readouterr().err.splitlines()[-1] == (
        "derive: gen is stale (8 files differ); run 'derive generate arm.urdf --tip tool0 --out "
        "gen' to update it")


@pytest.mark.skipif(shutil.which("pdflatex") is None, reason="needs pdflatex")
def test_a_compiled_write_up_does_not_make_the_tree_stale(own_tree, capsys):
    folder = own_tree / "planar_2r"
    subprocess.run(["pdflatex", "-interaction=nonstopmode", "-halt-on-error", "derivation.tex"],
                   cwd=folder, capture_output=True, timeout=300, check=True)
    assert {"derivation.aux", "derivation.log", "derivation.pdf"} <= {p.name for p in folder.iterdir()}
    assert main(["generate", "--check", "--out", "gen", "-q"]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip() == "gen is up to date"
    assert "derive: note: not derive's, so left alone and not compared: " in captured.err
    assert "gen/planar_2r/derivation.aux" in captured.err
    assert "gen/planar_2r/derivation.pdf" in captured.err
    assert main(["generate", "--out", "gen", "-q"]) == 0  # and a run keeps them
    assert (folder / "derivation.pdf").stat().st_size > 0


def test_a_file_derive_wrote_and_no_longer_writes_is_stale(own_tree, capsys):
    manifest = json.loads((own_tree / MANIFEST).read_text())
    manifest["robots"]["planar_2r"]["files"]["planar_2r/old.py"] = "0" * 64
    (own_tree / MANIFEST).write_text(json.dumps(manifest))
    (own_tree / "planar_2r" / "old.py").write_text("")
    assert main(["generate", "planar_2r", "--check", "--out", "gen", "-q"]) == 1
    assert "unexpected: gen/planar_2r/old.py" in capsys.readouterr().out


def without_origins(tree) -> None:
    manifest = json.loads((tree / MANIFEST).read_text())
    for entry in manifest["robots"].values():
        del entry["origin"]
    (tree / MANIFEST).write_text(json.dumps(manifest))


def test_an_earlier_manifest_reads_its_built_ins_by_name_and_says_so(own_tree, capsys):
    assert main(["generate", "planar_2r", "-o", "old", "-q"]) == 0
    without_origins(own_tree.parent / "old")
    capsys.readouterr()
    assert main(["generate", "--check", "--out", "old", "-q"]) == 1  # its manifest lacks them
    captured = capsys.readouterr()
    assert "derive: note: old/MANIFEST.json is an earlier derive's and records no origin of " \
           "planar_2r: taken as the built-in robots of those names" in captured.err
    assert captured.out.startswith("--- old/MANIFEST.json (on disk)")
    assert main(["generate", "--out", "old", "-q"]) == 0
    assert main(["generate", "--check", "--out", "old", "-q"]) == 0


def test_an_earlier_manifests_file_robot_must_be_named(own_tree, capsys):
    without_origins(own_tree)
    assert main(["generate", "--check", "--out", "gen", "-q"]) == 2
    error = capsys.readouterr().err
    assert error == ("derive: error: gen/MANIFEST.json is an earlier derive's and does not record "
                     "how the robot ur5 was loaded (from arm.urdf); name it: derive generate ROBOT "
                     "[--base LINK] [--tip LINK] --out gen\n")


def test_a_robots_file_that_is_gone_is_one_line(own_tree, capsys):
    (own_tree.parent / "arm.urdf").unlink()
    assert main(["generate", "--out", "gen", "-q"]) == 2
    assert capsys.readouterr().err == (
        "derive: error: gen/MANIFEST.json: robot ur5 was generated from arm.urdf, which is not "
        "there; run derive in the folder it was generated from, or name the robot's file on "
        "the command line\n")


@pytest.mark.parametrize("origin", [
    {"builtin": "Not A Name", "parametric": False},
    {"builtin": "puma560"},
    {"builtin": "puma560", "parametric": 0},
    {"file": "arm.urdf", "base": None, "parametric": False},
    {"file": "", "base": None, "tip": None, "parametric": False},
    {"file": "arm.urdf", "base": "a\nb", "tip": None, "parametric": False},
    {"file": "arm.urdf", "base": None, "tip": None, "parametric": False, "extra": 1},
    ["puma560"],
])
def test_the_manifest_schema_stays_strict_about_origins(origin):
    document = {"generator": {"derive": "0"}, "robots": {"arm": {
        "source": "arm.urdf", "sha256": "0" * 64, "files": {}, "origin": origin}}}
    with pytest.raises(ValueError, match="'robots'.arm: 'origin': expected"):
        validated_manifest(document)
