"""The ``coopctl`` command line.

``coopctl run [SCENARIO]`` runs the paper scenario (or a TOML scenario file). Until the
closed-chain simulation exists it prints the kinematics it would start from: with
``coopctl.DualArm`` available, both arms' joints and tool poses at the paper's start
plate pose; otherwise the paper arm's tool pose and Jacobian at two configurations.

Errors a user can cause (bad scenario path, a pose out of reach, ...) print one line
``coopctl: error: ...`` and exit with status 2, the argparse convention.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path
from typing import Any, TextIO

import numpy as np

import coopctl

# The paper's start pose of the plate, x0 = [x y z roll pitch yaw] (m, rad), section 5.
PAPER_START_POSE = (0.12, 0.0, 0.2, 0.15, 0.0, 0.0)

# A configuration away from the paper arm's singularities (rad), with the tool tilted
# (q2 + q3 + q4 != 0), so that the printed Jacobian has full rank and no zero pattern.
SAMPLE_CONFIGURATION = (0.3, -0.6, 1.1, -0.9, 0.4)

EXIT_USAGE = 2

TWIST_ROWS = ("vx", "vy", "vz", "wx", "wy", "wz")


def _version() -> str:
    try:
        return metadata.version("coopctl")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="coopctl",
        description="Two cooperating 5-DOF robot arms carrying one rigid plate.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    run = sub.add_parser(
        "run",
        help="run a scenario (the paper's by default)",
        description="Run a scenario: the paper's by default, or a TOML scenario file.",
    )
    run.add_argument(
        "scenario",
        nargs="?",
        default=None,
        metavar="SCENARIO",
        help="path of a TOML scenario file (default: the paper scenario)",
    )
    return parser


def _row(values: np.ndarray) -> str:
    # Entries below 5e-13 print as 0: they are rounding residue (and "-0.000000" misleads).
    v = np.where(np.abs(values) < 5e-13, 0.0, np.asarray(values, dtype=float))
    return " ".join(f"{x:10.6f}" for x in v)


def _print_pose(out: TextIO, title: str, pose: np.ndarray) -> None:
    print(title, file=out)
    print(f"  position [m]       {_row(pose[:3, 3])}", file=out)
    print(f"  approach axis z    {_row(pose[:3, 2])}", file=out)
    print("  homogeneous transform", file=out)
    for r in pose:
        print(f"    {_row(r)}", file=out)


def _print_jacobian(out: TextIO, jac: np.ndarray) -> None:
    print("  geometric Jacobian, rows [v of the tool origin; omega], base frame", file=out)
    for label, r in zip(TWIST_ROWS, jac):
        print(f"    {label} {_row(r)}", file=out)


def _single_arm_report(out: TextIO) -> None:
    arm = coopctl.Arm.paper()
    print(f"coopctl {_version()}: paper arm {arm.name!r} ({arm.dof} joints, standard DH)", file=out)
    print("(the closed-chain simulation is not available yet; showing the arm's kinematics)", file=out)
    for q in (np.zeros(arm.dof), np.array(SAMPLE_CONFIGURATION)):
        print("", file=out)
        _print_pose(out, f"tool pose fk(q) at q = [{', '.join(f'{x:g}' for x in q)}] rad", arm.fk(q))
        _print_jacobian(out, arm.jacobian(q))


def _dual_arms(dual: Any) -> tuple[Any, Any]:
    arms = getattr(dual, "arms", None)
    if arms is None or len(arms) != 2:
        raise coopctl.CoopctlError("DualArm exposes no pair of arms (expected DualArm.arms)")
    return arms[0], arms[1]


def _dual_arm_report(out: TextIO) -> None:
    dual_cls: Any = getattr(coopctl, "DualArm")
    dual = dual_cls.paper()
    x0 = np.array(PAPER_START_POSE)
    q1, q2 = dual.joints(x0)
    print(f"coopctl {_version()}: the paper's two arms holding the plate", file=out)
    print(f"plate pose x0 = [x y z roll pitch yaw] = [{', '.join(f'{x:g}' for x in x0)}] (m, rad)", file=out)
    for k, (arm, q) in enumerate(zip(_dual_arms(dual), (q1, q2)), start=1):
        print("", file=out)
        print(f"robot {k} joints q{k} [rad]  {_row(np.asarray(q))}", file=out)
        world = np.asarray(arm.base) @ np.asarray(arm.fk(q))
        _print_pose(out, f"robot {k} tool pose in the world:", world)


def _run(args: argparse.Namespace, out: TextIO) -> int:
    if args.scenario is not None:
        path = Path(args.scenario)
        if not path.exists():
            raise ValueError(f"scenario file {str(path)!r} does not exist")
        if not path.is_file():
            raise ValueError(f"scenario {str(path)!r} is not a file")
        print(
            f"coopctl: scenario files arrive with the simulation; {str(path)!r} was not read",
            file=out,
        )
        return 0
    if hasattr(coopctl, "DualArm"):
        _dual_arm_report(out)
    else:
        _single_arm_report(out)
    return 0


def _one_line(exc: BaseException) -> str:
    notes = getattr(exc, "__notes__", [])
    text = " ".join([str(exc), *(f"({n})" for n in notes)])
    return " ".join(text.split())


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``coopctl`` and ``python -m coopctl``; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        return _run(args, sys.stdout)
    except (coopctl.CoopctlError, ValueError) as exc:
        print(f"coopctl: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
