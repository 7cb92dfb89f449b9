"""The ``derive`` command: ``generate``, ``study``, ``show``, ``list``, ``export-urdf``, ``verify``,
``workspace``, ``excite`` and ``identify``.

Every command names robots the same way (:func:`derive.model.robot.load_robot`: a built-in name, a
robot file or a URDF, with a "did you mean" suggestion), takes ``-o``/``--out`` for where it
writes, and prints long work's progress on standard error (off with ``--quiet``).

Exit codes: 0 success, 1 the work failed (e.g. ``--check`` found stale files), 2 bad input
or usage, 130 interrupted (Ctrl-C). Errors are one line on stderr (non-printable characters
escaped as Python writes them), never a traceback.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from derive._version import __version__
from derive.codegen import TARGETS, default_targets
from derive.model.text import escaped
from derive.model.robot import (
    Robot,
    RobotFileError,
    builtin_robot_names,
    describe_robot,
    load_robot,
    with_length_parameters,
)

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as shells report it


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = _parser()
    arguments = parser.parse_args(argv)
    from derive.output.render import UsageError

    try:
        return arguments.run(arguments)
    except KeyboardInterrupt:
        print("derive: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (RobotFileError, UsageError) as error:
        print(f"derive: error: {escaped(str(error), limit=None)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as error:
        print(f"derive: error: {escaped(_os_error_text(error), limit=None)}", file=sys.stderr)
        return EXIT_FAILED


def _os_error_text(error: OSError) -> str:
    """``path: reason`` for an error about a file, else the error's own text."""
    if error.filename is None or error.strerror is None:
        return str(error)
    return f"{error.filename}: {error.strerror}"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="derive",
        description="Closed-form kinematics and code from a robot arm's DH table.",
        epilog="ROBOT is a built-in robot (" + ", ".join(builtin_robot_names())
        + "; 'derive list' describes them), a robot file (.toml) or a URDF (.urdf).",
    )
    parser.add_argument("--version", action="version", version=f"derive {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _generate_arguments(commands)
    _study_arguments(commands)
    _show_arguments(commands)
    _list_arguments(commands)
    _export_urdf_arguments(commands)
    _verify_arguments(commands)
    _workspace_command(commands)
    _excite_arguments(commands)
    _identify_arguments(commands)
    return parser


def _excite_arguments(commands: argparse._SubParsersAction) -> None:
    excite = commands.add_parser(
        "excite", help="an excitation trajectory for identification (Fourier series, CSV)",
        description="Choose a periodic Fourier-series trajectory (Swevers) within the joint "
        "limits and the velocity and acceleration bounds that makes the stacked base regressor "
        "W well conditioned (IPOPT); write t, q, qd, qdd at --rate and print cond(W) against "
        "random trajectories of the same bounds.")
    excite.add_argument("robot", metavar="ROBOT", help="built-in robot, robot file or URDF "
                        "with inertial data")
    excite.add_argument("-o", "--out", required=True, metavar="FILE.csv",
                        help="the trajectory: t, q1…qn, qd1…qdn, qdd1…qddn (file units)")
    excite.add_argument("--period", type=_positive_float, required=True, metavar="T",
                        help="period in s")
    excite.add_argument("--harmonics", type=_positive_int, required=True, metavar="H",
                        help="harmonics per joint")
    excite.add_argument("--velocity-limit", type=_positive_float, default=None, metavar="V",
                        help="|qd| bound for every joint (default: the file's velocity_limit)")
    excite.add_argument("--acceleration-limit", type=_positive_float, default=None, metavar="A",
                        help="|qdd| bound for every joint (default: V·2πH/T)")
    excite.add_argument("--rate", type=_positive_float, default=100.0, metavar="HZ",
                        help="samples per second in the CSV (default: 100)")
    excite.add_argument("--seed", type=_non_negative_int, default=0,
                        help="seed of the random start and comparison trajectories (default: 0)")
    _chain_options(excite)
    excite.set_defaults(run=_run_excite)


def _identify_arguments(commands: argparse._SubParsersAction) -> None:
    identify = commands.add_parser(
        "identify", help="measured joint data -> base parameters -> a consistent robot file",
        description="Estimate the base parameters from measured positions and torques "
        "(weighted least squares, each with its relative standard deviation), then a "
        "physically consistent set of inertial and drive parameters nearest them and the "
        "file's own, and write it as a robot file that derive generate accepts.")
    identify.add_argument("robot", metavar="ROBOT", help="built-in robot or robot file (TOML) "
                          "with inertial data: the geometry and the starting values")
    identify.add_argument("data", metavar="DATA.csv", help="t, q1…qn, tau1…taun and optionally "
                          "qd1…qdn, qdd1…qddn; q in the file's units, tau in N·m / N")
    identify.add_argument("-o", "--out", required=True, metavar="OUT.toml",
                          help="the identified robot file (new)")
    identify.add_argument("--plot", default=None, metavar="FILE.png",
                          help="measured against predicted torques per joint, residuals below")
    identify.add_argument("--cutoff", type=_positive_float, default=None, metavar="HZ",
                          help="low-pass cut-off when q is differentiated (default: 10 Hz)")
    identify.set_defaults(run=_run_identify)


def _run_excite(arguments: argparse.Namespace) -> int:
    from derive.studies.excite import ExcitationError, excite_command

    return _identification_step(lambda: excite_command(
        arguments.robot, arguments.out, period=arguments.period, harmonics=arguments.harmonics,
        velocity_limit=arguments.velocity_limit, acceleration_limit=arguments.acceleration_limit,
        rate=arguments.rate, seed=arguments.seed, base=arguments.base, tip=arguments.tip),
        ExcitationError)


def _run_identify(arguments: argparse.Namespace) -> int:
    from derive.studies.identify import IdentificationDataError, identify_command

    return _identification_step(lambda: identify_command(
        arguments.robot, arguments.data, arguments.out, plot=arguments.plot,
        cutoff=arguments.cutoff), IdentificationDataError)


def _identification_step(command: Callable[[], int], bad_input: type[Exception]) -> int:
    """Run ``command``: ``bad_input`` (the data or the bounds) is one line and exit 2, an
    optimisation that did not converge one line and exit 1."""
    from derive.studies.opti_setup import OptimizationError

    try:
        return command()
    except bad_input as error:
        print(f"derive: error: {escaped(str(error), limit=None)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OptimizationError as error:
        print(f"derive: error: {escaped(str(error), limit=None)}", file=sys.stderr)
        return EXIT_FAILED


def _generate_arguments(commands: argparse._SubParsersAction) -> None:
    generate = commands.add_parser(
        "generate", help="derive robots and write their generated modules",
        description="Derive each robot and write its generated files into DIR/<robot>/.",
    )
    generate.add_argument("robots", nargs="*", metavar="ROBOT",
                          help="built-in robot name or robot file (default: every built-in robot)")
    generate.add_argument("-o", "--out", default="generated", metavar="DIR",
                          help="output folder (default: generated)")
    generate.add_argument("--check", action="store_true",
                          help="write nothing; print a diff and exit 1 when DIR is stale")
    generate.add_argument("--targets", type=_target_list, default=None, metavar="T[,T...]",
                          help="targets to write (default: " + ", ".join(default_targets())
                          + "; all: " + ", ".join(TARGETS) + ")")
    generate.add_argument("--parametric", action="store_true",
                          help="turn every non-zero constant DH length into a parameter (a2, d4, "
                               "...), an input of the _parametric functions")
    generate.add_argument("--latex-width", default=None, metavar="W",
                          help="column width the LaTeX is laid out for: onecolumn (345 pt), "
                          "twocolumn (221 pt), ieee (252 pt) or a width in pt (default: the "
                          "width DIR/MANIFEST.json records, else onecolumn)")
    _chain_options(generate)
    _quiet_option(generate)
    generate.set_defaults(run=_run_generate)


def _study_arguments(commands: argparse._SubParsersAction) -> None:
    study = commands.add_parser(
        "study", help="the seed study: sweep, step-15 matrices, twists, plots, animation",
        description="Reproduce the seed report's study for a robot: print its step-15 "
        "matrices, write twists.csv, figures and animation.gif into DIR.",
    )
    study.add_argument("robot", nargs="?", default="denso_hsr", metavar="ROBOT",
                       help="built-in robot name or robot file (default: denso_hsr)")
    study.add_argument("-o", "--out", default=None, metavar="DIR",
                       help="output folder, derive's own: new, empty or an earlier study's "
                       "(default: out/<robot>)")
    study.add_argument("--reproduce-seed", action="store_true",
                       help="also compute the report's own twists (trapveltraj N = 102, J at theta = 0)")
    _chain_options(study)
    _quiet_option(study)
    study.set_defaults(run=_run_study)


def _show_arguments(commands: argparse._SubParsersAction) -> None:
    show = commands.add_parser(
        "show", help="print a robot's DH table, joints and frames",
        description="Print the robot as derive read it (like the toolbox's showdetails): its "
        "table with units and limits, joint variables, parameters, frames and dynamics.",
    )
    show.add_argument("robot", metavar="ROBOT", help="built-in robot name or robot file")
    show.add_argument("--dh", action="store_true",
                      help="also print equivalent standard and modified DH tables, with the "
                      "base and tool transforms they need")
    _chain_options(show)
    show.set_defaults(run=_run_show)


def _list_arguments(commands: argparse._SubParsersAction) -> None:
    listing = commands.add_parser(
        "list", help="list the built-in robots",
        description="List the built-in robots: name, degrees of freedom, convention, whether "
        "the file has inertial data, and title.",
    )
    listing.set_defaults(run=_run_list)


def _export_urdf_arguments(commands: argparse._SubParsersAction) -> None:
    export_urdf = commands.add_parser(
        "export-urdf", help="write a robot's URDF (links at the DH frames, metres)",
        description="Write the robot as URDF: links at the DH frames (link_i, tool_link), "
        "joints from the table, limits from the file, lengths converted to metres, and "
        "simple cylinders along the links as visuals.",
    )
    export_urdf.add_argument("robot", metavar="ROBOT", help="built-in robot name or robot file")
    export_urdf.add_argument("-o", "--out", "--output", dest="out", default=None, metavar="FILE",
                             help="write FILE atomically (default: standard output)")
    _chain_options(export_urdf)
    export_urdf.set_defaults(run=_run_export_urdf)


def _verify_arguments(commands: argparse._SubParsersAction) -> None:
    verify = commands.add_parser(
        "verify",
        help="compare the symbolic result, generated modules, finite differences and oracles",
        description="Evaluate the robot at K random configurations within its limits along "
        "independent paths (SymPy, the NumPy and CasADi modules, finite differences, and "
        "roboticstoolbox-python and Pinocchio where installed); print the largest "
        "disagreement per pair and exit 1 when any exceeds its tolerance.",
    )
    verify.add_argument("robot", metavar="ROBOT", help="built-in robot name or robot file")
    verify.add_argument("--samples", type=_positive_int, default=100, metavar="K",
                        help="number of random configurations (default: 100)")
    verify.add_argument("--seed", type=_non_negative_int, default=0, metavar="S",
                        help="seed of the random configurations, an integer >= 0 (default: 0)")
    _chain_options(verify)
    verify.set_defaults(run=_run_verify)


def _quiet_option(command: argparse.ArgumentParser) -> None:
    """--quiet: no progress lines (robot and stage) on standard error."""
    command.add_argument("-q", "--quiet", action="store_true",
                         help="print no progress (robot and stage) on standard error")


def _progress(arguments: argparse.Namespace) -> Callable[[str], None] | None:
    """The progress printer of a command with --quiet: stderr, flushed, or None when quiet."""
    if arguments.quiet:
        return None
    return lambda line: print(f"{line}...", file=sys.stderr, flush=True)



def _workspace_command(commands: argparse._SubParsersAction) -> None:
    """``derive workspace``: sampled reachability and manipulability maps on Dask."""
    workspace = commands.add_parser(
        "workspace", help="sample the workspace: reachability and manipulability maps (Dask)",
        description="Sample N joint configurations uniformly within the limits, evaluate the "
        "generated NumPy module in Dask blocks and write DIR/<robot>/workspace.npz (voxel counts, "
        "reachability index, manipulability statistics, bounding box, volume) and figures. "
        "Needs the scale extra: pip install 'derive[scale]'.",
    )
    workspace.add_argument("robot", metavar="ROBOT", help="built-in robot name or robot file")
    workspace.add_argument("--samples", type=_sample_count, default=1_000_000, metavar="N",
                           help="joint configurations, e.g. 1000000 or 1e8 (default: 1e6)")
    workspace.add_argument("--voxel", type=_positive_float, default=None, metavar="SIZE",
                           help="voxel edge in the file's length unit (default: 1/40 of the "
                           "workspace's largest extent, from a pilot sample)")
    workspace.add_argument("--out", "-o", default="out/workspace", metavar="DIR",
                           help="output folder, owned by derive (default: out/workspace)")
    workspace.add_argument("--seed", type=_non_negative_int, default=0, metavar="S",
                           help="block b draws from numpy.random.default_rng([S, b]) (default: 0)")
    workspace.add_argument("--block", type=_sample_count, default=None, metavar="B",
                           help="samples per Dask block, at most 4194304 (default: 131072); the "
                           "maps are bit for bit the same for the same seed and block on any scheduler")
    where = workspace.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="a dask.distributed scheduler (tcp://host:8786; derive gives up after "
                       "60 s without an answer), or 'threads' or 'synchronous' (default: threads)")
    where.add_argument("--workers", type=_positive_int, default=0, metavar="W",
                       help="start a LocalCluster of W single-threaded worker processes (at most "
                       "one per core)")
    _chain_options(workspace)
    _quiet_option(workspace)
    workspace.set_defaults(run=_run_workspace)


def _sample_count(text: str) -> int:
    """A positive integer, also written as 1e8."""
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not (value.is_integer() and 1 <= value <= 1e15):
        raise argparse.ArgumentTypeError(f"expected a positive whole number such as 1000000 or 1e8, got {text!r}")
    return int(value)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def _run_workspace(arguments: argparse.Namespace) -> int:
    from derive.studies.workspace import (
        DEFAULT_BLOCK,
        check_output_folder,
        summary_lines,
        workspace_map,
        write_workspace,
    )

    robot = _robot(arguments, arguments.robot)
    check_output_folder(arguments.out)
    result = workspace_map(
        robot, arguments.samples, voxel=arguments.voxel, seed=arguments.seed,
        block=arguments.block or DEFAULT_BLOCK, scheduler=arguments.scheduler,
        workers=arguments.workers, progress=not arguments.quiet,
        report=lambda line: print(line, file=sys.stderr, flush=True))
    print("\n".join(summary_lines(result)))
    written = write_workspace(result, robot, arguments.out)
    print(f"wrote {len(written)} files into {arguments.out}:")
    for path in written:
        print(f"  {path}")
    return EXIT_OK


def _chain_options(command: argparse.ArgumentParser) -> None:
    """--base and --tip: which chain of a URDF (link names) the robot is."""
    command.add_argument("--base", default=None, metavar="LINK",
                         help="a URDF's first link of the chain (default: its root link)")
    command.add_argument("--tip", default=None, metavar="LINK",
                         help="a URDF's last link of the chain (default: its only leaf link)")


def _robot(arguments: argparse.Namespace, name: str) -> Robot:
    """The robot ``name`` (built-in, robot file or URDF), with the chain options applied."""
    return load_robot(name, base=arguments.base, tip=arguments.tip)


def _target_list(text: str) -> list[str]:
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in TARGETS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f"unknown target {(unknown or [text])[0]!r}; expected one of: " + ", ".join(TARGETS))
    return names


def _run_generate(arguments: argparse.Namespace) -> int:
    from derive.output.render import check, generate, output_folder, read_manifest
    from derive.output.sources import recorded_robots

    robots = [_robot(arguments, name) for name in arguments.robots] or None
    if robots is None and (arguments.base is not None or arguments.tip is not None):
        raise RobotFileError("--base and --tip choose the chain of a URDF given as ROBOT")
    if arguments.parametric:
        if robots is None:  # the folder's own robots, else every built-in
            out = Path(arguments.out)
            robots = recorded_robots(read_manifest(output_folder(out), out), out, _note) or None
        robots = [with_length_parameters(robot)
                  for robot in robots or map(load_robot, builtin_robot_names())]
    targets = arguments.targets
    report = print if not arguments.check else (lambda line: print(line, file=sys.stderr))
    if arguments.check:
        problems = check(robots, arguments.out, targets=targets, report=report,
                         latex_width=arguments.latex_width,
                         progress=_progress(arguments), note=_note)
        for problem in problems:
            print(problem)
        if problems:
            print(f"derive: {arguments.out} is stale ({len(problems)} files differ); "
                  f"run '{_regenerate_command(arguments)}' to update it", file=sys.stderr)
            return EXIT_FAILED
        print(f"{arguments.out} is up to date")
        return EXIT_OK
    written = generate(robots, arguments.out, targets=targets, report=report,
                       latex_width=arguments.latex_width,
                       progress=_progress(arguments), note=_note)
    target = f" (a link to {os.path.realpath(arguments.out)})" if os.path.islink(arguments.out) else ""
    print(f"wrote {len(written)} files into {arguments.out}{target}:")
    for path in written:
        print(f"  {path}")
    return EXIT_OK


def _note(line: str) -> None:
    print(f"derive: note: {line}", file=sys.stderr, flush=True)


def _regenerate_command(arguments: argparse.Namespace) -> str:
    """The ``derive generate`` command that rewrites what ``--check`` compared: the same
    robots (none: the folder's own) and options, into the same ``--out``."""
    from derive.output.render import out_option

    words = ["derive", "generate", *arguments.robots]
    for option, value in (("--base", arguments.base), ("--tip", arguments.tip),
                          ("--targets", ",".join(arguments.targets or ()) or None),
                          ("--latex-width", arguments.latex_width)):
        if value is not None:
            words += [option, value]
    words += ["--parametric"] if arguments.parametric else []
    return escaped(shlex.join(words) + out_option(arguments.out), limit=None)


def _run_study(arguments: argparse.Namespace) -> int:
    from derive.studies.study import run_study

    run_study(_robot(arguments, arguments.robot), arguments.out, reproduce_seed=arguments.reproduce_seed,
              report=lambda line: print(line, flush=True), progress=_progress(arguments),
              warn=lambda line: print(f"derive: warning: {line}", file=sys.stderr, flush=True))
    return EXIT_OK


def _run_list(arguments: argparse.Namespace) -> int:
    robots = [load_robot(name) for name in builtin_robot_names()]
    rows = [["name", "DOF", "convention", "dynamics", "title"]]
    rows += [[robot.name, str(robot.dof), robot.convention.value,
              "yes" if robot.has_dynamics else "no", robot.title] for robot in robots]
    widths = [max(len(row[column]) for row in rows) for column in range(len(rows[0]) - 1)]
    for row in rows:
        print("  ".join([*(cell.ljust(width) for cell, width in zip(row, widths, strict=False)), row[-1]]))
    return EXIT_OK


def _run_show(arguments: argparse.Namespace) -> int:
    from derive.symbolic.dh_extraction import DhExtractionError, describe_dh, dh_tables

    robot = _robot(arguments, arguments.robot)
    print(describe_robot(robot))
    from derive.codegen.ik_routines import ik_summary

    print(ik_summary(robot))  # closed-form inverse kinematics, or why there is none
    if arguments.dh:
        try:
            text = describe_dh(dh_tables(robot))
        except DhExtractionError as error:
            print(f"derive: error: {error}", file=sys.stderr)
            return EXIT_FAILED
        print("\n" + text)
    return EXIT_OK


def _positive_int(text: str) -> int:
    return _integer_at_least(text, 1, "a positive integer")


def _non_negative_int(text: str) -> int:
    return _integer_at_least(text, 0, "an integer >= 0")


def _integer_at_least(text: str, minimum: int, expected: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = minimum - 1
    if value < minimum:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
    return value


def _run_export_urdf(arguments: argparse.Namespace) -> int:
    from derive.check.urdf_export import UrdfError, urdf_from_robot

    try:
        text = urdf_from_robot(_robot(arguments, arguments.robot))
    except UrdfError as error:
        print(f"derive: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if arguments.out is None:
        sys.stdout.write(text)
    else:
        from derive.output.render import write_file

        write_file(arguments.out, text)
        print(f"wrote {arguments.out}")
    return EXIT_OK


def _run_verify(arguments: argparse.Namespace) -> int:
    from derive.check.verify import verify

    result = verify(_robot(arguments, arguments.robot), arguments.samples, arguments.seed)
    print(result.table())
    return EXIT_OK if result.ok else EXIT_FAILED
