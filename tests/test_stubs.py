"""The typed stubs are what a type checker sees: code using the API correctly checks
clean, and misuse is reported (so the stubs are found and are not `Any`).
`scripts/test.sh` separately runs `mypy.stubtest coopctl._core` against the built module."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

GOOD = """
import numpy as np
import numpy.typing as npt
import coopctl

arm: coopctl.Arm = coopctl.Arm.paper()
t: npt.NDArray[np.float64] = arm.fk([0.0] * 5)
frames = arm.frames(np.zeros(5))
j = arm.jacobian(np.zeros(arm.dof))
b = arm.jacobian_dot_qd([0.0] * 5, [0.0] * 5)
n: int = arm.dof
rows: list[coopctl.DH] = arm.dh
d: float = rows[0].d
link = coopctl.Link(mass=1.0, com=[0.0, 0.0, 0.0], inertia=np.eye(3))
arm2 = coopctl.Arm(dh=rows, links=[link] * 5, limits=[(-1.0, 1.0)] * 5, name="x")
moved = arm2.with_base(np.eye(4))
try:
    arm.fk([0.0] * 4)
except coopctl.UnreachableError as e:
    err: coopctl.CoopctlError = e
"""

BAD = {
    "missing argument": "coopctl.Arm.paper().fk()",
    "int is not str": "s: str = coopctl.Arm.paper().dof",
    "no such method": "coopctl.Arm.paper().inverse_kinematic_typo([0.0] * 6)",
    "keyword-only": "coopctl.DH(0.1, 0.0, 0.0)",
    "final class": "class MyArm(coopctl.Arm): ...",
}


@pytest.fixture(scope="module")
def mypy_report(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[str]]:
    """One `mypy --strict` run over the good snippet and every bad one (a run costs seconds)."""
    tmp = tmp_path_factory.mktemp("stubs")
    files = {"good": GOOD, **{f"bad_{i}": "import coopctl\n" + src + "\n" for i, src in enumerate(BAD.values())}}
    for name, src in files.items():
        (tmp / f"{name}.py").write_text(textwrap.dedent(src))
    res = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--no-incremental", "--cache-dir", str(tmp / "cache")]
        + [f"{name}.py" for name in files],
        capture_output=True,
        text=True,
        cwd=tmp,
        timeout=300,
        check=False,
    )
    assert "error: Cannot find implementation or library stub" not in res.stdout, res.stdout
    report: dict[str, list[str]] = {name: [] for name in files}
    for line in res.stdout.splitlines():
        name = line.split(".py:", 1)[0]
        if name in report and ": error:" in line:
            report[name].append(line)
    return report


def test_correct_use_type_checks(mypy_report: dict[str, list[str]]) -> None:
    assert mypy_report["good"] == []


@pytest.mark.parametrize("index, case", list(enumerate(BAD)))
def test_misuse_is_reported(mypy_report: dict[str, list[str]], index: int, case: str) -> None:
    assert mypy_report[f"bad_{index}"], f"mypy accepted: {BAD[case]}"
