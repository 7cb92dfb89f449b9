"""The seed study's run and folder: ``run_study`` writes the numbers of
:mod:`~derive.studies.study_sweep` and the figures of :mod:`~derive.studies.study_figures` into
a folder the study owns, listed by its ``STUDY.json``.

Reproduces sections VI-1 and VI-2 of the seed report for any robot, driven by the robot's
generated NumPy module (rendered in memory, exactly what ``derive generate`` writes). The
twists are computed correctly, ξ(t) = J(q(t)) q̇(t) with q̇ the analytic derivative of the
sweep; ``reproduce_seed=True`` also computes the report's own numbers (``trapveltraj`` with
N = 102 and Jacobians taken at θ = 0, see ``seed_twists``) to show how far its Figure 10 is off.
For a robot with inertial data it also gives the joint torques along the sweep,
τ(t) = inverse_dynamics(q(t), q̇(t), q̈(t)) with the analytic q̇ and q̈.
"""

from __future__ import annotations

import hashlib
import json
import re
import tempfile
from collections.abc import Callable
from pathlib import Path

from derive.model.robot import FileKindError, Robot, describe_robot, load_robot, read_regular_file
from derive.output.render import (
    UsageError,
    check_destination,
    import_generated,
    output_folder,
    output_lock,
    write_tree,
)
from derive.studies.study_figures import (
    animate,
    plot_endpoint_path,
    plot_joint_profiles,
    plot_seed_comparison,
    plot_torques,
    plot_twists,
)
from derive.studies.study_sweep import (
    limit_warnings,
    seed_twists,
    step15_report,
    sweep_torques,
    sweep_twists,
    write_torques_csv,
    write_twists_csv,
)
from derive.studies.study_figures import chain_frames, link_points  # noqa: F401  (their earlier path)
from derive.studies.trajectory import seed_sweep

STUDY_MANIFEST = "STUDY.json"
MAX_STUDY_MANIFEST_BYTES = 1 << 20
STUDY_FILE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*\Z")  # plain names in the folder


def run_study(
    robot_name: str | Robot = "denso_hsr",
    out_dir: str | Path | None = None,
    *,
    reproduce_seed: bool = False,
    report: Callable[[str], None] = print,
    progress: Callable[[str], None] | None = None,
    warn: Callable[[str], None] | None = None,
) -> list[Path]:
    """Run the seed study for a robot and write its figures, CSV files and animation.

    A robot with inertial data also gets ``torques.csv`` and ``torques.png``. The output
    folder is the study's own, as ``derive generate``'s is: it must be new, empty or an
    earlier study's (its ``STUDY.json`` lists the files the study wrote); everything is
    produced first and the folder replaced in one atomic swap, files of an earlier run that
    this one does not produce are removed, and files of the user's are kept (and refused
    where the study writes).

    Args:
        robot_name: built-in robot name, robot-file or URDF path, or a loaded Robot.
        out_dir: output folder (default ``out/<robot>/``).
        reproduce_seed: also write the report's own (mistaken) twists, ``twists_seed.*``.
        report: receives every line of the printed summary.
        progress: receives one line per stage (deriving, each figure, animation frames).
        warn: receives warnings, e.g. a sweep beyond the file's position, velocity or effort
            limits (default: ``report``).

    Returns:
        The written files (under ``out_dir`` as given), in the order they were produced.

    Raises:
        UsageError: the folder is not empty and not a study's, or a user's file is in the way.
    """
    robot = robot_name if isinstance(robot_name, Robot) else load_robot(robot_name)
    shown = Path(out_dir) if out_dir is not None else Path("out") / robot.name
    out = output_folder(shown)
    names = study_files(robot, reproduce_seed)
    previous = read_study_manifest(out, shown)
    check_destination(out, shown, names, owned=previous, manifest=STUDY_MANIFEST)
    say = progress or (lambda line: None)
    say(f"{robot.name}: deriving and rendering the NumPy module")
    module = import_generated(robot, "numpy")
    sweep = seed_sweep(robot.dof)
    report(describe_robot(robot))
    report("")
    for line in step15_report(robot, module, sweep):
        report(line)
    torques = sweep_torques(module, sweep) if robot.has_dynamics else None
    for line in limit_warnings(robot, sweep, torques):
        (warn or report)(line)
    with tempfile.TemporaryDirectory(prefix="derive-study-") as scratch:
        folder = Path(scratch)
        twists = sweep_twists(module, sweep)
        write_twists_csv(twists, folder / "twists.csv")
        say(f"{robot.name}: plotting twists.png")
        plot_twists(robot, twists, folder / "twists.png")
        if torques is not None:
            write_torques_csv(module.JOINT_NAMES, torques, folder / "torques.csv")
            say(f"{robot.name}: plotting torques.png")
            plot_torques(robot, torques, folder / "torques.png")
        say(f"{robot.name}: plotting joint_profiles.png and endpoint_path.png")
        plot_joint_profiles(robot, sweep, folder / "joint_profiles.png")
        plot_endpoint_path(robot, module, sweep, folder / "endpoint_path.png")
        if reproduce_seed:
            seed = seed_twists(module, sweep)
            write_twists_csv(seed, folder / "twists_seed.csv")
            plot_seed_comparison(robot, seed, twists, folder / "twists_seed.png")
        animate(robot, module, sweep, folder / "animation.gif", say)
        contents = {name: (folder / name).read_bytes() for name in names}
    contents[STUDY_MANIFEST] = study_manifest(robot, contents)
    out.parent.mkdir(parents=True, exist_ok=True)
    with output_lock(out, shown, report=report):
        previous = read_study_manifest(out, shown)
        stale = [name for name in previous if name not in contents]
        write_tree(contents, out, shown, owned={STUDY_MANIFEST, *previous}, removed=stale,
                   manifest=STUDY_MANIFEST)
    written = [shown / name for name in names]
    report("")
    report(f"wrote {len(written)} files into {shown}" + (
        f" (removed {', '.join(sorted(stale))}, which this run does not produce)" if stale else "")
        + ":")
    for path in written:
        report(f"  {path}")
    return written


# -- the study's folder -------------------------------------------------------------------


def study_files(robot: Robot, reproduce_seed: bool) -> list[str]:
    """The names of the files the study writes for ``robot``, in the order they are produced."""
    names = ["twists.csv", "twists.png"]
    if robot.has_dynamics:
        names += ["torques.csv", "torques.png"]
    names += ["joint_profiles.png", "endpoint_path.png"]
    if reproduce_seed:
        names += ["twists_seed.csv", "twists_seed.png"]
    return [*names, "animation.gif"]


def study_manifest(robot: Robot, contents: dict[str, bytes]) -> str:
    """``STUDY.json``: the robot (name, source, sha256) and the sha256 of every file written."""
    document = {"study": {"robot": robot.name, "source": robot.source.path,
                          "sha256": robot.source.sha256,
                          "files": {name: hashlib.sha256(data).hexdigest()
                                    for name, data in sorted(contents.items())}}}
    return json.dumps(document, indent=2, sort_keys=True, ensure_ascii=True) + "\n"


def read_study_manifest(out: Path, shown: Path) -> dict[str, str]:
    """File name → sha256 of the study files in ``out``; empty for a new or empty folder.

    Raises:
        UsageError: ``out`` is not empty and has no regular ``STUDY.json`` of the shape
            :func:`study_manifest` writes: it is not a study's folder.
    """
    if not out.is_dir() or not any(out.iterdir()):
        return {}
    try:
        data = read_regular_file(out / STUDY_MANIFEST, MAX_STUDY_MANIFEST_BYTES, follow_symlinks=False)
        if len(data) > MAX_STUDY_MANIFEST_BYTES:
            raise ValueError(f"larger than {MAX_STUDY_MANIFEST_BYTES} bytes")
        document = json.loads(data)
        study = document["study"] if isinstance(document, dict) and set(document) == {"study"} else None
        files = study.get("files") if isinstance(study, dict) else None
        if not isinstance(files, dict) or not all(
                isinstance(name, str) and STUDY_FILE_NAME.match(name) and isinstance(digest, str)
                for name, digest in files.items()):
            raise ValueError("expected {\"study\": {..., \"files\": {name: sha256}}} with plain file names")
        return files
    except FileNotFoundError:
        earlier = _study_written_before_manifests(out)
        if earlier is not None:
            return earlier
        reason = f"it has no {STUDY_MANIFEST}"
    except (OSError, FileKindError) as error:
        reason = f"its {STUDY_MANIFEST} cannot be read ({getattr(error, 'strerror', None) or error})"
    except (ValueError, RecursionError) as error:
        reason = f"its {STUDY_MANIFEST} is not derive's: {str(error)[:80]}"
    raise UsageError(f"{shown}: not a derive study folder ({reason}); nothing was changed. "
                     "Choose an empty or new folder")


STUDY_FILE_NAMES = frozenset(
    "twists.csv twists.png torques.csv torques.png joint_profiles.png endpoint_path.png "
    "twists_seed.csv twists_seed.png animation.gif".split())


def _study_written_before_manifests(out: Path) -> dict[str, str] | None:
    """A folder of an earlier derive's study (before ``STUDY.json``): regular files, each
    with a name the study writes, and ``twists.csv`` among them; None for anything else."""
    entries = list(out.iterdir())
    names = {entry.name for entry in entries}
    if ("twists.csv" in names and names <= STUDY_FILE_NAMES
            and all(entry.is_file() and not entry.is_symlink() for entry in entries)):
        return dict.fromkeys(sorted(names), "")
    return None

