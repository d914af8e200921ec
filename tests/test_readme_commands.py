"""The README's shell commands exit 0 (issue 8): every `coopctl ...` line of its ```sh
blocks that runs in seconds is run here, in a scratch directory that sees the
checkout's examples/. Left out, and why: `pip install .` and `bash scripts/test.sh`
(they are this test run), `coopctl bench-control` (25 s; tests/test_bench_control.py
runs it on a subset), `python examples/monte_carlo.py` (tests/test_monte_carlo.py) and
`cargo bench` (minutes). Every ```python block is also run, as a script of its own (so a
block that starts worker processes needs, and shows, the `__main__` guard)."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SLOW = ("coopctl bench-control",)


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    out = []
    for block in re.findall(r"```sh\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            cmd = line.split("#", 1)[0].strip()
            for part in (p.strip() for p in cmd.split("&&")):
                if part.startswith("coopctl") and not part.startswith(SLOW):
                    out.append(part)
    return out


def test_the_readme_has_the_commands_this_test_runs() -> None:
    cmds = readme_commands()
    assert "coopctl run" in cmds and "coopctl run --duration 0.5 --no-plots --out quick" in cmds
    assert any(c.startswith("coopctl init") for c in cmds) and "coopctl show paper" in cmds


@pytest.mark.parametrize("cmd", readme_commands())
def test_a_readme_command_exits_0(cmd: str, tmp_path: Path) -> None:
    os.symlink(ROOT / "examples", tmp_path / "examples")
    args = shlex.split(cmd)
    if args[:2] == ["coopctl", "run"] and "--no-plots" not in args:
        args.append("--no-plots")  # the figures are tested in test_plots; this is about the command
    proc = subprocess.run([sys.executable, "-m", "coopctl", *args[1:]], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600, check=False)
    assert proc.returncode == 0, f"{cmd}: {proc.stdout[-2000:]}{proc.stderr[-2000:]}"


def readme_python_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_the_readme_has_python_blocks() -> None:
    assert len(readme_python_blocks()) >= 8


@pytest.mark.parametrize("index", range(len(readme_python_blocks())))
def test_a_readme_python_block_runs_as_a_script(index: int, tmp_path: Path) -> None:
    block = readme_python_blocks()[index]
    os.symlink(ROOT / "examples", tmp_path / "examples")
    script = tmp_path / f"block_{index}.py"
    script.write_text(block, encoding="utf-8")
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                          timeout=600, check=False, env=env)
    assert proc.returncode == 0, f"README python block {index} ({block.splitlines()[0]!r}): {proc.stderr[-2000:]}"
