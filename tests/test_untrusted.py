"""Robot files are untrusted input: a corpus of bad files, fuzzing, identifier safety,
atomic output and the generated functions' behaviour on bad runtime input."""

from __future__ import annotations

import os
import signal
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import tomllib
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import derive.output.render
from derive.cli import main
from derive.output.render import generate, import_generated
from derive.model.robot import RobotFileError, load_robot, parse_robot
from tests.conftest import DATA, REPO

BAD = sorted((DATA / "bad").glob("*.toml"))
CANARY = Path("/tmp/pwned")


def expected_fragment(path: Path) -> str:
    first = path.read_text(encoding="utf-8-sig").splitlines()[0]  # utf8_bom.toml starts with a BOM
    assert first.startswith("# expect: "), f"{path.name} must start with '# expect: <fragment>'"
    return first.removeprefix("# expect: ")


def test_the_corpus_covers_enough_cases():
    assert len(BAD) >= 50


@pytest.mark.parametrize("path", BAD, ids=lambda path: path.stem)
def test_bad_file_exits_2_with_one_clear_line_and_writes_nothing(path, tmp_path, capsys):
    CANARY.unlink(missing_ok=True)
    out = tmp_path / "out"
    assert main(["generate", str(path), "--out", str(out), "--quiet"]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"derive: error: {path}")
    assert expected_fragment(path) in lines[0]
    assert "Traceback" not in captured.err and captured.out == ""
    assert not out.exists() and list(tmp_path.iterdir()) == []
    assert not CANARY.exists()


@pytest.mark.parametrize("make", [
    lambda path: os.mkfifo(path),
    lambda path: path.symlink_to("/dev/zero"),
    lambda path: path.mkdir(),
], ids=["fifo", "dev_zero", "folder"])
def test_a_robot_file_that_is_not_a_regular_file_is_refused_without_reading(tmp_path, make):
    path = tmp_path / "arm.toml"
    make(path)
    command = [sys.executable, "-m", "derive", "show", str(path)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=60)  # a FIFO must not block
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert lines[0].startswith(f"derive: error: {path}: expected a robot file (a regular file), found a ")


def test_a_symlink_to_a_regular_robot_file_is_read(tmp_path):
    link = tmp_path / "arm.toml"
    link.symlink_to(REPO / "derive" / "robots" / "planar_2r.toml")
    assert load_robot(link).name == "planar_2r"


def test_bad_file_from_the_command_line_has_no_traceback(tmp_path):
    path = DATA / "bad" / "inject_expression.toml"
    result = subprocess.run([sys.executable, "-m", "derive", "generate", str(path), "--out", "o"],
                            cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and "unexpected character" in result.stderr
    assert list(tmp_path.iterdir()) == []


# -- fuzzing -----------------------------------------------------------------------------

VALID_FILES = [REPO / "derive" / "robots" / "denso_hsr.toml", *sorted((DATA / "robots").glob("*.toml"))]
toml_scalars = st.one_of(
    st.integers(-10**20, 10**20), st.floats(allow_nan=True, allow_infinity=True), st.booleans(),
    st.text(max_size=40), st.sampled_from(["pi", "revolute", "prismatic", "fixed", "deg", "rad",
                                           "1/0", "sqrt(-1)", "(((", "a1 + 2", "q1", "\\phi"]),
)
toml_values = st.recursive(
    toml_scalars, lambda children: st.lists(children, max_size=4)
    | st.dictionaries(st.sampled_from(["name", "type", "d", "a", "alpha", "theta", "offset",
                                       "limits", "latex", "xyz", "rpy", "x"]), children, max_size=6),
    max_leaves=20,
)


def toml_text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return {float("inf"): "inf", float("-inf"): "-inf"}.get(value, "nan" if value != value else repr(value))
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.encode("unicode_escape").decode("ascii").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(toml_text(item) for item in value) + "]"
    return "{" + ", ".join(f"{key} = {toml_text(item)}" for key, item in value.items()) + "}"


def assert_loads_or_refuses(data: bytes) -> None:
    started = time.perf_counter()
    try:
        parse_robot(data, "fuzz.toml")
    except RobotFileError:
        pass
    assert time.perf_counter() - started < 5, "one robot file must never take seconds to refuse"


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(["name", "title", "convention", "angle_unit", "length_unit",
                                        "parameters", "joints", "base", "tool", "extra"]),
                       toml_values, max_size=8))
def test_random_documents_load_or_raise_the_loader_error(document):
    text = "\n".join(f"{key} = {toml_text(value)}" for key, value in document.items())
    assert_loads_or_refuses(text.encode())


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(VALID_FILES), st.data())
def test_mutated_valid_files_load_or_raise_the_loader_error(path, data):
    text = bytearray(path.read_bytes())
    for _ in range(data.draw(st.integers(1, 4))):
        position = data.draw(st.integers(0, len(text) - 1))
        action = data.draw(st.sampled_from(["delete", "replace", "insert"]))
        byte = data.draw(st.sampled_from(b'"=[]{}\n#-.0123456789eapi()*/ \\_'))
        if action == "delete":
            del text[position]
        elif action == "replace":
            text[position] = byte
        else:
            text.insert(position, byte)
    assert_loads_or_refuses(bytes(text))


# -- identifier safety -------------------------------------------------------------------

names = st.from_regex(r"[A-Za-z][A-Za-z0-9_]{0,7}", fullmatch=True)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(names, st.sampled_from(["revolute", "prismatic", "fixed"]),
                          st.integers(-3, 3), st.sampled_from([0, 90, -90, 180, 30])),
                min_size=1, max_size=4),
       st.sampled_from(["standard", "modified"]))
def test_any_robot_that_loads_generates_a_module_that_imports_and_runs(rows, convention):
    joints = []
    for index, (name, kind, length, angle) in enumerate(rows):
        fields = {"revolute": f"d = {length}", "prismatic": f"theta = {angle}",
                  "fixed": f"theta = {angle}\nd = {length}"}[kind]
        joints.append(f'[[joints]]\nname = "{name}"\ntype = "{kind}"\n{fields}\na = {index}\nalpha = {angle}\n')
    text = f'name = "fuzzed"\nconvention = "{convention}"\n' + "".join(joints)
    try:
        robot = parse_robot(text.encode(), "fuzzed.toml")
    except RobotFileError:
        return
    module = import_generated(robot, "numpy")
    q = np.linspace(-1, 1, robot.dof)
    assert module.forward(q).shape == (4, 4)
    assert module.transforms(q).shape == (len(robot.joints), 4, 4)
    assert np.isfinite(module.jacobian(q)).all()
    assert module.twist(q, q).shape == (6,)


# -- atomic output -----------------------------------------------------------------------


def tree(folder: Path) -> dict[str, bytes]:
    return {path.relative_to(folder).as_posix(): path.read_bytes()
            for path in sorted(folder.rglob("*")) if path.is_file() and "__pycache__" not in path.parts}


def old_tree(tmp_path: Path) -> Path:
    """A previous output folder: the committed tree with one file marked as old."""
    out = tmp_path / "generated"
    shutil.copytree(REPO / "generated", out, ignore=shutil.ignore_patterns("__pycache__"))
    module = out / "denso_hsr" / "kinematics_numpy.py"
    module.write_text(module.read_text() + "# old\n")
    return out


def test_an_emitter_failing_midway_leaves_the_previous_tree_untouched(tmp_path, monkeypatch):
    out = old_tree(tmp_path)
    before = tree(out)
    original = derive.output.render.render_robot

    def failing(robot, *arguments, **keywords):
        if robot.name == "craig_arm":
            raise RuntimeError("emitter failed")
        return original(robot, *arguments, **keywords)

    monkeypatch.setattr(derive.output.render, "render_robot", failing)
    with pytest.raises(RuntimeError, match="emitter failed"):
        generate(["denso_hsr", DATA / "robots" / "craig_arm.toml"], out)
    assert tree(out) == before
    assert sorted(path.name for path in tmp_path.iterdir()) == ["generated"]


def test_a_write_failing_midway_leaves_the_previous_tree_untouched(tmp_path, monkeypatch):
    out = old_tree(tmp_path)
    before = tree(out)
    original = Path.write_text
    calls = []

    def failing(self, *arguments, **keywords):
        calls.append(self)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return original(self, *arguments, **keywords)

    monkeypatch.setattr(Path, "write_text", failing)
    with pytest.raises(OSError):
        generate("denso_hsr", out)
    assert tree(out) == before
    assert sorted(path.name for path in tmp_path.iterdir()) == ["generated"]


@pytest.mark.exhaustive
def test_a_killed_run_leaves_the_old_tree_or_the_new_one(tmp_path):
    command = [sys.executable, "-m", "derive", "generate", "denso_hsr"]  # into ./generated
    finished = old_tree(tmp_path / "finished")
    subprocess.run(command, cwd=finished.parent, check=True, capture_output=True, timeout=300)
    new = tree(finished)
    seen = set()
    for attempt, delay in enumerate(np.linspace(0.2, 1.6, 12)):  # a run takes about 1 s
        trial = tmp_path / f"trial{attempt}"
        trial.mkdir()
        out = old_tree(trial)
        old = tree(out)
        assert old != new
        process = subprocess.Popen(command, cwd=out.parent, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL, start_new_session=True)
        time.sleep(delay)
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
        result = tree(out)
        assert result in (old, new), f"killed after {delay:.2f} s: a mix of old and new files"
        seen.add("new" if result == new else "old")
    print(f"killed runs left: {sorted(seen)}")


def test_a_foreign_folder_is_refused_not_replaced(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["generate", "denso_hsr", "--out", str(tmp_path)]) == 2
    assert "not a derive output folder" in capsys.readouterr().err
    assert [path.name for path in tmp_path.iterdir()] == ["notes.txt"]


# -- generated functions at runtime ------------------------------------------------------


def test_nan_in_gives_nan_out_and_inputs_are_not_mutated(hsr):
    q = np.array([0.1, np.nan, 3.0, 0.2])
    copy = q.copy()
    jacobian = hsr.jacobian(q)
    assert np.isnan(jacobian[:2, :2]).all() and jacobian[2, 2] == -1
    assert np.isnan(hsr.forward(q)[0, 0])
    np.testing.assert_array_equal(q, copy)
    qd = np.ones((3, 4))
    qd_copy = qd.copy()
    hsr.twist(np.zeros((3, 4)), qd)
    np.testing.assert_array_equal(qd, qd_copy)


def test_integer_and_list_input_is_accepted(hsr):
    np.testing.assert_array_equal(hsr.forward([0, 0, 0, 0]), hsr.forward(np.zeros(4)))


@pytest.mark.parametrize("value", [["a", "b", "c", "d"], np.ones(4, dtype=complex), np.array([None] * 4),
                                   np.ones(4, dtype=bool)])
def test_wrong_dtypes_raise_type_error(hsr, value):
    with pytest.raises(TypeError, match="real numeric array"):
        hsr.jacobian(value)


def test_bad_toml_examples_are_really_toml_where_they_claim_to_be():
    """Guard for the corpus: files expected to fail validation must parse as TOML."""
    for path in BAD:
        if "not valid TOML" not in expected_fragment(path) and "bytes" not in expected_fragment(path):
            tomllib.loads(path.read_text(encoding="utf-8-sig"))


# -- command line and study edges --------------------------------------------------------


@pytest.mark.parametrize("seed", ["-1", "x", "1.5"])
def test_a_bad_verify_seed_is_a_usage_error(seed, capsys):
    with pytest.raises(SystemExit) as raised:
        main(["verify", "planar_2r", "--seed", seed])
    assert raised.value.code == 2
    error = capsys.readouterr().err
    assert f"argument --seed: expected an integer >= 0, got '{seed}'" in error
    assert "Traceback" not in error


def test_a_title_with_dollar_signs_is_plotted_as_text_not_mathtext(tmp_path):
    from derive.studies.study import plot_endpoint_path, plot_twists, sweep_twists
    from derive.studies.trajectory import seed_sweep

    text = (REPO / "derive" / "robots" / "planar_2r.toml").read_text()
    title_line = next(line for line in text.splitlines() if line.startswith("title = "))
    robot = parse_robot(text.replace(title_line, 'title = "$\\\\frac{$ 50%"').encode(), "titled.toml")
    assert robot.title == "$\\frac{$ 50%"
    module = import_generated(robot, "numpy")
    sweep = seed_sweep(robot.dof)
    plot_twists(robot, sweep_twists(module, sweep), tmp_path / "twists.png")
    plot_endpoint_path(robot, module, sweep, tmp_path / "endpoint_path.png")
    assert (tmp_path / "twists.png").stat().st_size > 0
    assert (tmp_path / "endpoint_path.png").stat().st_size > 0


def test_long_names_are_cut_and_control_characters_escaped_in_messages():
    """A 10 kB unknown field or parameter name gives a short line; a path with control
    characters is escaped, never echoed raw to the terminal."""
    header = 'name = "arm"\nangle_unit = "deg"\n'
    for text in (header + "x" * 10_000 + " = 1\n", header + "[parameters]\n" + "p" * 10_000 + "_ = 1\n"):
        with pytest.raises(RobotFileError) as raised:
            parse_robot(text.encode(), "arm.toml")
        assert len(str(raised.value)) < 500, str(raised.value)[:200]
    with pytest.raises(RobotFileError) as raised:
        parse_robot(b'name = "arm"\n', "arm\x1b[2J\n.toml")
    message = str(raised.value)
    assert message.startswith("arm\\x1b[2J\\n.toml: ") and "\x1b" not in message and "\n" not in message
