"""The ``derive`` command: ``generate``, ``show`` (and the study, when installed).

Exit codes: 0 success, 1 the work failed (e.g. ``--check`` found stale files), 2 bad input
or usage. Errors are one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

import sympy as sp

from derive.codegen import TARGETS, default_targets
from derive.robot import AngleUnit, Joint, JointType, Robot, RobotFileError, load_robot

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = _parser()
    arguments = parser.parse_args(argv)
    from derive.render import UsageError

    try:
        return arguments.run(arguments)
    except (RobotFileError, UsageError) as error:
        print(f"derive: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as error:
        print(f"derive: error: {error}", file=sys.stderr)
        return EXIT_FAILED


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="derive",
        description="Closed-form kinematics and code from a robot arm's DH table.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    generate = commands.add_parser(
        "generate", help="derive robots and write their generated modules",
        description="Derive each robot and write its generated files into DIR/<robot>/.",
    )
    generate.add_argument("robots", nargs="*", metavar="ROBOT",
                          help="built-in robot name or robot file (default: every built-in robot)")
    generate.add_argument("--out", default="generated", metavar="DIR",
                          help="output folder (default: generated)")
    generate.add_argument("--check", action="store_true",
                          help="write nothing; print a diff and exit 1 when DIR is stale")
    generate.add_argument("--targets", type=_target_list, default=None, metavar="T[,T...]",
                          help="targets to write (default: " + ", ".join(default_targets())
                          + "; all: " + ", ".join(TARGETS) + ")")
    generate.set_defaults(run=_run_generate)

    show = commands.add_parser("show", help="print a robot's DH table, joints and frames")
    show.add_argument("robot", metavar="ROBOT", help="built-in robot name or robot file")
    show.set_defaults(run=_run_show)
    return parser


def _target_list(text: str) -> list[str]:
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in TARGETS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f"unknown target {(unknown or [text])[0]!r}; expected one of: " + ", ".join(TARGETS))
    return names


def _run_generate(arguments: argparse.Namespace) -> int:
    from derive.render import check, generate

    robots = arguments.robots or None
    targets = arguments.targets
    report = print if not arguments.check else (lambda line: print(line, file=sys.stderr))
    if arguments.check:
        problems = check(robots, arguments.out, targets=targets, report=report)
        for problem in problems:
            print(problem)
        if problems:
            print(f"derive: {arguments.out} is stale ({len(problems)} files differ); "
                  "run 'derive generate' to update it", file=sys.stderr)
            return EXIT_FAILED
        print(f"{arguments.out} is up to date")
        return EXIT_OK
    written = generate(robots, arguments.out, targets=targets, report=report)
    print(f"wrote {len(written)} files into {arguments.out}:")
    for path in written:
        print(f"  {path}")
    return EXIT_OK


def _run_show(arguments: argparse.Namespace) -> int:
    print(describe_robot(load_robot(arguments.robot)))
    return EXIT_OK


def describe_robot(robot: Robot) -> str:
    """A readable summary like the MATLAB toolbox's ``showdetails``: table, joints, frames."""
    unit = robot.angle_unit.value
    length = robot.length_unit
    headers = ["Idx", "Joint", "Type", f"theta [{unit}]", f"d [{length}]", f"a [{length}]",
               f"alpha [{unit}]", "Limits"]
    rows = [[str(joint.index), joint.name, joint.type.value, *_dh_text(robot, joint),
             _limits_text(robot, joint)] for joint in robot.joints]
    widths = [max(len(row[column]) for row in [headers, *rows]) for column in range(len(headers))]

    def line(cells: list[str]) -> str:
        return "  ".join(cell.ljust(width) for cell, width in zip(cells, widths, strict=True)).rstrip()

    moving = ", ".join(f"{joint.name} ({joint.type.value})" for joint in robot.moving_joints)
    parts = [
        f"Robot: {robot.name} ({robot.title})",
        f"Source: {robot.source.path} (sha256 {robot.source.sha256[:12]}...)",
        f"Convention: {robot.convention.value} DH; angles in {unit}, lengths in {length}; "
        f"{len(robot.joints)} rows, {robot.dof} DOF",
        "",
        line(headers),
        line(["-" * width for width in widths]),
        *(line(row) for row in rows),
        "",
        f"Joint variables q: {moving}",
        f"Parameters: " + (", ".join(f"{p.name} = {p.value}" for p in robot.parameters) or "none"),
        f"Frames: 0 (base{', with [base] transform' if robot.base else ''}) -> "
        + " -> ".join(str(joint.index) for joint in robot.joints)
        + (" -> tool" if robot.tool else ""),
        f"Jacobian: 6x{robot.dof}, rows [v; omega], base frame, at the origin of the "
        + ("tool frame" if robot.tool else f"frame {len(robot.joints)}"),
    ]
    return "\n".join(parts)


def _dh_text(robot: Robot, joint: Joint) -> list[str]:
    def angle(value: sp.Expr) -> sp.Expr:
        return value * 180 / sp.pi if robot.angle_unit is AngleUnit.DEG else value

    def variable(value: sp.Expr) -> str:
        return joint.name if value == 0 else f"{joint.name} + {value}"

    theta = variable(angle(joint.offset)) if joint.type is JointType.REVOLUTE else str(angle(joint.theta))
    d = variable(joint.offset) if joint.type is JointType.PRISMATIC else str(joint.d)
    return [theta, d, str(joint.a), str(angle(joint.alpha))]


def _limits_text(robot: Robot, joint: Joint) -> str:
    if joint.limits is None:
        return "-"
    low, high = joint.limits
    if joint.type is JointType.REVOLUTE and robot.angle_unit is AngleUnit.DEG:
        low, high = math.degrees(low), math.degrees(high)
    return f"[{low:g}, {high:g}]"
