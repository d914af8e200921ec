"""The ``coopctl`` command line: exit codes, clean one-line errors, and printed numbers
that agree with the Python API."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import coopctl
from coopctl import cli

FLOAT = r"-?\d+\.\d+"


def run_cli(*args: str, module: bool = True) -> subprocess.CompletedProcess[str]:
    if module:
        cmd = [sys.executable, "-m", "coopctl", *args]
    else:
        script = shutil.which("coopctl", path=os.path.dirname(sys.executable)) or shutil.which("coopctl")
        assert script is not None, "the coopctl console script is not installed"
        cmd = [script, *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)


def numbers_after(label: str, text: str, count: int) -> list[np.ndarray]:
    """Every line group that follows `label`: the `count` numbers on its line."""
    out = []
    for m in re.finditer(re.escape(label) + r"(.*)", text):
        values = [float(v) for v in re.findall(FLOAT, m.group(1))]
        assert len(values) == count, m.group(0)
        out.append(np.array(values))
    return out


def matrix_after(header: str, text: str, rows: int, cols: int) -> list[np.ndarray]:
    lines = text.splitlines()
    out = []
    for i, line in enumerate(lines):
        if line.strip().startswith(header):
            block = [[float(v) for v in re.findall(FLOAT, lines[i + 1 + r])] for r in range(rows)]
            assert all(len(b) == cols for b in block), lines[i : i + 1 + rows]
            out.append(np.array(block))
    return out


@pytest.mark.parametrize("module", [True, False], ids=["python -m coopctl", "coopctl script"])
def test_run_exits_zero_and_prints_the_pose(module: bool) -> None:
    res = run_cli("run", module=module)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    if hasattr(coopctl, "DualArm"):
        check_dual_arm_report(res.stdout, coopctl.DualArm)
    else:
        check_single_arm_report(res.stdout)


def check_single_arm_report(text: str) -> None:
    arm = coopctl.Arm.paper()
    positions = numbers_after("position [m]", text, 3)
    poses = matrix_after("homogeneous transform", text, 4, 4)
    jacobians = matrix_after("geometric Jacobian", text, 6, 5)
    assert len(positions) == len(poses) == len(jacobians) == 2
    # q = 0 by hand: tool at (0.4, 0, -0.023) pointing down.
    np.testing.assert_allclose(positions[0], [0.4, 0.0, -0.023], atol=1e-6)
    for q, pose, jac in zip((np.zeros(5), np.array(cli.SAMPLE_CONFIGURATION)), poses, jacobians):
        np.testing.assert_allclose(pose, arm.fk(q), atol=1e-6)
        np.testing.assert_allclose(jac, arm.jacobian(q), atol=1e-6)
    # The second configuration must really differ from the first.
    assert np.abs(poses[1] - poses[0]).max() > 0.05


def check_dual_arm_report(text: str, dual_cls: Any) -> None:
    dual = dual_cls.paper()
    q1, q2 = dual.joints(np.array(cli.PAPER_START_POSE))
    arms = dual.arms
    joints = [numbers_after(f"robot {k} joints q{k} [rad]", text, len(q))[0] for k, q in ((1, q1), (2, q2))]
    poses = matrix_after("homogeneous transform", text, 4, 4)
    assert len(poses) == 2
    for arm, q, printed_q, pose in zip(arms, (q1, q2), joints, poses):
        np.testing.assert_allclose(printed_q, q, atol=1e-6)
        np.testing.assert_allclose(pose, np.asarray(arm.base) @ np.asarray(arm.fk(q)), atol=1e-6)


def test_dual_arm_branch_prints_world_tool_poses(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    # A stand-in with the interface the CLI relies on; its truth is built here from
    # Arm.paper() and a base at (0.5, 0, 0) turned by pi about z (DESIGN.md section 1).
    base2 = np.diag([-1.0, -1.0, 1.0, 1.0])
    base2[0, 3] = 0.5
    arms = (coopctl.Arm.paper(), coopctl.Arm.paper().with_base(base2))
    qs = (np.array([0.0, -0.5, 1.0, -0.4, 0.15]), np.array([0.0, -0.6, 1.2, -0.5, -0.15]))
    seen: list[np.ndarray] = []

    def joints(x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        seen.append(np.asarray(x0))
        return qs

    fake = SimpleNamespace(paper=lambda: SimpleNamespace(joints=joints, arms=arms))
    monkeypatch.setattr(coopctl, "DualArm", fake, raising=False)
    assert cli.main(["run"]) == 0
    text = capsys.readouterr().out
    np.testing.assert_allclose(seen[0], [0.12, 0.0, 0.2, 0.15, 0.0, 0.0], atol=0)
    check_dual_arm_report(text, fake)
    # Robot 2's world pose is not its base-frame pose: the base transform was applied.
    poses = matrix_after("homogeneous transform", text, 4, 4)
    assert np.abs(poses[1] - arms[1].fk(qs[1])).max() > 0.1


def test_missing_scenario_fails_cleanly() -> None:
    res = run_cli("run", "nonexistent.toml")
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("coopctl: error: ")
    assert "nonexistent.toml" in lines[0]
    assert res.stdout == ""


def test_existing_scenario_is_acknowledged(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "paper.toml"
    path.write_text("[scenario]\n")
    assert cli.main(["run", str(path)]) == 0
    assert "scenario files arrive with the simulation" in capsys.readouterr().out


def test_a_scenario_path_that_is_a_directory_fails(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["run", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("coopctl: error: ")


@pytest.mark.parametrize(
    "exc",
    [
        coopctl.UnreachableError("arm: pose out of reach"),
        coopctl.CoopctlError("something\nspanning lines"),
        ValueError("q: expected shape (5,), got shape (4,)"),
    ],
)
def test_library_errors_become_one_line_and_exit_2(
    exc: Exception, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def boom(out: object) -> None:
        raise exc

    monkeypatch.setattr(cli, "_single_arm_report", boom)
    monkeypatch.setattr(cli, "_dual_arm_report", boom)
    assert cli.main(["run"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("coopctl: error: ")
    assert " ".join(str(exc).split()) in err


def test_error_notes_are_kept_on_the_line(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    exc = ValueError("must be real number, not str")
    exc.add_note("while processing 'd'")

    def boom(out: object) -> None:
        raise exc

    monkeypatch.setattr(cli, "_single_arm_report", boom)
    monkeypatch.setattr(cli, "_dual_arm_report", boom)
    assert cli.main(["run"]) == 2
    assert "while processing 'd'" in capsys.readouterr().err


def test_unexpected_errors_are_not_hidden(monkeypatch: pytest.MonkeyPatch) -> None:
    # Only user-causable errors are turned into exit 2; a bug must show its traceback.
    def boom(out: object) -> None:
        raise RuntimeError("bug")

    monkeypatch.setattr(cli, "_single_arm_report", boom)
    monkeypatch.setattr(cli, "_dual_arm_report", boom)
    with pytest.raises(RuntimeError):
        cli.main(["run"])


def test_version() -> None:
    res = run_cli("--version")
    assert res.returncode == 0
    assert res.stdout.strip() == f"coopctl {metadata.version('coopctl')}"


def test_help_lists_run() -> None:
    res = run_cli("--help")
    assert res.returncode == 0
    assert "run" in res.stdout and "usage: coopctl" in res.stdout


def test_no_command_prints_usage_and_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([]) == 2
    assert "usage: coopctl" in capsys.readouterr().out


def test_unknown_argument_is_a_usage_error() -> None:
    res = run_cli("run", "--frobnicate")
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
