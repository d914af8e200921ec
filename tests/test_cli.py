"""The ``coopctl`` command line: a real run writes its figures, report and results (and
the results are the library's), exit codes, clean one-line errors."""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

import coopctl
from coopctl import cli
from coopctl import scenario as scn

ROOT = Path(__file__).resolve().parents[1]


def run_cli(*args: str, module: bool = True, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    if module:
        cmd = [sys.executable, "-m", "coopctl", *args]
    else:
        script = shutil.which("coopctl", path=os.path.dirname(sys.executable)) or shutil.which("coopctl")
        assert script is not None, "the coopctl console script is not installed"
        cmd = [script, *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False, cwd=cwd)


def quick_file(tmp_path: Path, duration: float = 0.5) -> Path:
    """The PD example shortened (the paper scenario at full length is not for tests)."""
    s = dataclasses.replace(scn.load(ROOT / "examples" / "pd_quick.toml"), duration=duration)
    path = tmp_path / "quick.toml"
    path.write_text(s.to_toml())
    return path


def test_run_writes_figures_report_and_results(tmp_path: Path) -> None:
    path = quick_file(tmp_path)
    out = tmp_path / "out"
    res = run_cli("run", str(path), "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    pngs = sorted(p.name for p in out.glob("*.png"))
    for label in ("pd", "pd-no-gravity"):
        for c in ("x", "z", "roll", "pitch"):
            assert f"track_{label}_{c}.png" in pngs
        assert f"torques_{label}.png" in pngs
    assert "tracking_error.png" in pngs and "squeeze.png" in pngs
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (out / "report.md").read_text()
    for needle in ("total time T", "0.5 s", "initial error", "control rate", "1000 Hz", "disturbance",
                   "(1 + 0.1 sin(pi t / T)) tau", "payload mass x0.8", "RMS error x [mm]", "peak |squeeze| [N]",
                   "max constraint violation", "run time [s]", "hold RMS error z [mm]", "torque chatter", "| outcome | completed | completed |"):
        assert needle in report, needle
    assert "RMS error pitch [mrad]" in res.stdout
    # results.npz holds the library's numbers: the same scenario run in-process.
    data = np.load(out / "results.npz")
    direct = scn.run_scenario(scn.load(path))
    for run in direct.runs:
        np.testing.assert_array_equal(data[f"{run.label}/x0"], run.result.x0)
        np.testing.assert_array_equal(data[f"{run.label}/tau_applied"], run.result.tau_applied)
        np.testing.assert_array_equal(data[f"{run.label}/metrics/rms_error"], run.result.metrics["rms_error"])
        np.testing.assert_array_equal(data[f"{run.label}/metrics/hold_rms_error"], run.result.metrics["hold_rms_error"])
        assert data[f"{run.label}/diagnostics"].shape == run.result.diagnostics.shape
        np.testing.assert_array_equal(data[f"{run.label}/diagnostics"], run.result.diagnostics)
        assert list(data[f"{run.label}/diagnostic_names"]) == run.result.diagnostic_names
        # The printed RMS (mm) is the metric's.
        rms_x = 1e3 * run.result.metrics["rms_error"][0]
        assert f"{rms_x:.4g}" in res.stdout


@pytest.mark.parametrize("module", [True, False], ids=["python -m coopctl", "coopctl script"])
def test_no_plots_writes_report_and_results_only(tmp_path: Path, module: bool) -> None:
    res = run_cli("run", str(quick_file(tmp_path, 0.1)), "--no-plots", module=module, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    out = tmp_path / cli.DEFAULT_OUT
    assert (out / "report.md").exists() and (out / "results.npz").exists()
    assert not list(out.glob("*.png"))


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_the_output_directory_follows_the_umask(tmp_path: Path, umask: int) -> None:
    old = os.umask(umask)
    try:
        assert cli.main(["run", str(quick_file(tmp_path, 0.05)), "--no-plots", "--quiet", "--out", str(tmp_path / "o")]) == 0
    finally:
        os.umask(old)
    for p in (tmp_path / "o", tmp_path / "o" / "report.md"):
        mode = p.stat().st_mode & 0o777
        assert mode == (0o777 if p.is_dir() else 0o666) & ~umask, (p.name, oct(mode))


def test_a_raising_python_controller_fails_its_run_and_the_others_are_written(tmp_path: Path) -> None:
    (tmp_path / "bad_laws.py").write_text(
        "import numpy as np\n"
        "def boom(t, m, r):\n"
        "    if t >= 0.02:\n"
        "        raise RuntimeError('bug in my law')\n"
        "    return np.zeros(5), np.zeros(5)\n"
    )
    s = dataclasses.replace(scn.load(ROOT / "examples" / "pd_quick.toml"), duration=0.05)
    text = s.to_toml() + '\n[[controllers]]\nkind = "python"\nlabel = "mine"\ncallable = "bad_laws:boom"\n'
    (tmp_path / "s.toml").write_text(text)
    env_path = os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, "-m", "coopctl", "run", "s.toml", "--no-plots", "--out", "o"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300, check=False, env=dict(os.environ, PYTHONPATH=env_path))
    assert proc.returncode == 1, proc.stderr  # a run whose outcome is not the expected one
    assert "Traceback" not in proc.stderr
    data = np.load(tmp_path / "o" / "results.npz")
    labels = {k.split("/")[0] for k in data.files}
    assert "mine" in labels and len(labels) == len(s.controllers) + 1
    # How each run ended is in the npz too, not only in the report.
    assert str(data["mine/outcome"]) == "failed"
    assert "RuntimeError: bug in my law" in str(data["mine/error"])
    assert 0.02 <= float(data["mine/failure_time"]) < 0.05
    for c in s.controllers:
        assert str(data[f"{c.name}/outcome"]) == "completed" and str(data[f"{c.name}/error"]) == ""
        assert np.isnan(data[f"{c.name}/failure_time"])
    report = (tmp_path / "o" / "report.md").read_text()
    assert "RuntimeError: bug in my law" in report


def test_a_shortened_run_calls_an_expected_failure_inconclusive_everywhere(tmp_path: Path) -> None:
    res = run_cli("run", "--duration", "0.3", "--no-plots", "--out", str(tmp_path / "o"))
    assert res.returncode == 0, res.stderr
    report = (tmp_path / "o" / "report.md").read_text()
    for text in (res.stdout, report):
        assert "NOT as expected" not in text and "fails (inconclusive: cut short by --duration)" in text


def test_the_default_run_is_the_paper_comparison(tmp_path: Path) -> None:
    res = run_cli("run", "--duration", "0.05", "--no-plots", "--out", str(tmp_path / "o"))
    missing = [c.kind for c in scn.Scenario.paper().controllers if not hasattr(coopctl.Controller, c.kind)]
    if missing:
        # Until every paper controller is built in, the run refuses clearly.
        assert res.returncode == 2
        assert res.stderr.count("\n") == 1 and res.stderr.startswith("coopctl: error: ")
        assert f"'{missing[0]}' is not available in this build" in res.stderr
    else:
        # 0.05 s is too short for the printed law to break: it is expected to fail, and
        # completing a run cut short by --duration says nothing against that, so it is
        # reported as inconclusive with exit 0 (the README's quick look).
        assert res.returncode == 0, res.stderr
        assert "adaptive-robust: inconclusive: completed the run shortened to T = 0.05 s" in res.stdout
        report = (tmp_path / "o" / "report.md").read_text()
        assert "| metric | adaptive | adaptive-robust |" in report
        assert "(1 + 0.1 sin(pi t / T)) tau" in report


def test_a_failing_run_is_reported_with_exit_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    s = dataclasses.replace(
        scn.load(quick_file(tmp_path)),
        controllers=(scn.ControllerSpec(kind="pd", label="unstable", gains={"kp": 3000.0, "kd": 0.0}),),
    )
    path = tmp_path / "bad.toml"
    path.write_text(s.to_toml())
    assert cli.main(["run", str(path), "--out", str(tmp_path / "o")]) == 1
    out = capsys.readouterr().out
    assert "failed at t = " in out and "max_joint_speed" in out
    assert (tmp_path / "o" / "track_unstable_roll.png").exists()
    assert "failed at t = " in (tmp_path / "o" / "report.md").read_text()


def test_an_expected_failure_exits_0_and_an_unexpected_completion_exits_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base = scn.load(quick_file(tmp_path))
    unstable = scn.ControllerSpec(kind="pd", label="unstable", gains={"kp": 3000.0, "kd": 0.0}, expect="fails")
    path = tmp_path / "expected.toml"
    path.write_text(dataclasses.replace(base, controllers=(unstable,)).to_toml())
    assert scn.load(path).controllers[0].expect == "fails"
    assert cli.main(["run", str(path), "--no-plots", "--out", str(tmp_path / "o")]) == 0
    assert "unstable: failed, as the scenario expects" in capsys.readouterr().out
    stable = scn.ControllerSpec(kind="pd", label="stable", expect="fails")
    path.write_text(dataclasses.replace(base, controllers=(stable,)).to_toml())
    assert cli.main(["run", str(path), "--no-plots", "--out", str(tmp_path / "o2")]) == 1
    assert "completed, but the scenario expects it to fail" in capsys.readouterr().out


def test_a_bad_expectation_names_the_key(tmp_path: Path) -> None:
    text = quick_file(tmp_path).read_text().replace('label = "pd"', 'label = "pd"\nexpect = "maybe"', 1)
    bad = tmp_path / "bad_expect.toml"
    bad.write_text(text)
    with pytest.raises(scn.ScenarioError, match="expect"):
        scn.load(bad)


def test_a_fails_run_that_completes_its_full_length_still_fails_the_command(tmp_path: Path) -> None:
    # Not shortened (the file's own T): a run expected to fail that completes is exit 1.
    s = dataclasses.replace(scn.load(ROOT / "examples" / "pd_quick.toml"), duration=0.05)
    c = s.controllers[0]
    s = dataclasses.replace(s, controllers=(dataclasses.replace(c, expect="fails"),))
    path = tmp_path / "s.toml"
    path.write_text(s.to_toml())
    res = run_cli("run", str(path), "--no-plots", "--out", str(tmp_path / "o"))
    assert res.returncode == 1, res.stderr
    assert "completed, but the scenario expects it to fail" in res.stdout
    # and a --duration that does not shorten it changes nothing
    res = run_cli("run", str(path), "--duration", "0.05", "--no-plots", "--out", str(tmp_path / "p"))
    assert res.returncode == 1, res.stderr


def test_a_bad_duration_override_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["run", "--duration", "-1"]) == 2
    assert "--duration" in capsys.readouterr().err


def test_missing_scenario_fails_cleanly() -> None:
    res = run_cli("run", "nonexistent.toml")
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("coopctl: error: ")
    assert "nonexistent.toml" in lines[0]
    assert res.stdout == ""


def test_an_invalid_scenario_file_names_the_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "paper.toml"
    path.write_text("[scenario]\nnmae = 'x'\n")
    assert cli.main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("coopctl: error: ") and "[scenario] nmae" in err and err.count("\n") == 1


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
    exc: Exception, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    monkeypatch.chdir(tmp_path)  # --out is checked before the run: a clean directory
    def boom(out: object) -> None:
        raise exc

    monkeypatch.setattr(cli, "run_scenario", boom)
    assert cli.main(["run"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("coopctl: error: ")
    assert " ".join(str(exc).split()) in err


def test_error_notes_are_kept_on_the_line(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    monkeypatch.chdir(tmp_path)
    exc = ValueError("must be real number, not str")
    exc.add_note("while processing 'd'")

    def boom(out: object) -> None:
        raise exc

    monkeypatch.setattr(cli, "run_scenario", boom)
    assert cli.main(["run"]) == 2
    assert "while processing 'd'" in capsys.readouterr().err


def test_unexpected_errors_are_not_hidden(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.chdir(tmp_path)
    # Only user-causable errors are turned into exit 2; a bug must show its traceback.
    def boom(out: object) -> None:
        raise RuntimeError("bug")

    monkeypatch.setattr(cli, "run_scenario", boom)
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


def _python_controller_scenario(tmp_path: Path, body: str, entry: str) -> subprocess.CompletedProcess[str]:
    """``coopctl run`` of pd_quick (0.05 s) plus a ``kind = "python"`` controller
    ``laws_for_test:<entry>`` whose module is ``body``."""
    (tmp_path / "laws_for_test.py").write_text("import sys\nimport numpy as np\n" + body)
    s = dataclasses.replace(scn.load(ROOT / "examples" / "pd_quick.toml"), duration=0.05)
    text = s.to_toml() + f'\n[[controllers]]\nkind = "python"\nlabel = "mine"\ncallable = "laws_for_test:{entry}"\n'
    (tmp_path / "s.toml").write_text(text)
    env_path = os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-m", "coopctl", "run", "s.toml", "--no-plots", "--out", "o"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300, check=False, env=dict(os.environ, PYTHONPATH=env_path))


def test_a_python_controller_calling_sys_exit_fails_its_own_run(tmp_path: Path) -> None:
    """sys.exit(7) inside a controller made coopctl exit 7 with nothing written."""
    proc = _python_controller_scenario(tmp_path, "def bye(t, m, r):\n    if t >= 0.02:\n        sys.exit(7)\n    return np.zeros(10)\n", "bye")
    assert proc.returncode == 1, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    report = (tmp_path / "o" / "report.md").read_text()
    assert "SystemExit" in report
    labels = {k.split("/")[0] for k in np.load(tmp_path / "o" / "results.npz").files}
    assert "mine" in labels


def test_a_python_controller_class_that_cannot_be_built_is_a_set_up_error_naming_it(tmp_path: Path) -> None:
    body = "class Broken:\n    def __init__(self, system):\n        raise RuntimeError('no hardware')\n    def __call__(self, t, m, r):\n        return np.zeros(10)\n"
    proc = _python_controller_scenario(tmp_path, body, "Broken")
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert "controller 'mine' (python): laws_for_test:Broken(system, **gains) raised RuntimeError: no hardware" in proc.stderr
    body = ("class BadGains:\n    def __init__(self, system):\n        pass\n    @property\n    def gains(self):\n"
            "        raise KeyError('x')\n    def __call__(self, t, m, r):\n        return np.zeros(10)\n")
    sub = tmp_path / "gains"
    sub.mkdir()
    proc = _python_controller_scenario(sub, body, "BadGains")
    assert proc.returncode == 0, proc.stderr  # a gains property that raises: the run stands without them
    assert "Traceback" not in proc.stderr


def test_unreadable_scenario_files_are_one_line_errors_naming_the_file(tmp_path: Path) -> None:
    binary = tmp_path / "b.toml"
    binary.write_bytes(b"\xff\xfe\x00\x81" * 10)
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    for path, what in ((binary, "not a text (UTF-8) file"), (deep, "nested too deeply")):
        res = run_cli("run", str(path), "--no-plots", "--out", str(tmp_path / "o"))
        assert res.returncode == 2, res.stderr
        assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr, res.stderr
        assert str(path) in res.stderr and what in res.stderr, res.stderr


def test_a_scenarios_python_module_beside_it_is_found_from_another_directory(tmp_path: Path) -> None:
    """The module a scenario names was looked up in the current directory only."""
    sub = tmp_path / "study"
    sub.mkdir()
    (sub / "beside_laws.py").write_text("import numpy as np\ndef zero(t, m, r):\n    return np.zeros(10)\n")
    s = dataclasses.replace(scn.load(ROOT / "examples" / "pd_quick.toml"), duration=0.02)
    (sub / "s.toml").write_text(s.to_toml() + '\n[[controllers]]\nkind = "python"\nlabel = "mine"\ncallable = "beside_laws:zero"\n')
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run([sys.executable, "-m", "coopctl", "run", str(sub / "s.toml"), "--no-plots", "--out", str(tmp_path / "o")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "mine" in {k.split("/")[0] for k in np.load(tmp_path / "o" / "results.npz").files}


def test_bench_control_refuses_empty_or_repeated_selections(tmp_path: Path) -> None:
    for args, what in ((["--cases", ""], "--cases: names no case"), (["--cases", "exact,exact"], "names a case twice"),
                       (["--controllers", ","], "--controllers: names no controller")):
        res = run_cli("bench-control", *args, "--no-plots", "--out", str(tmp_path / "b"))
        assert res.returncode == 2 and what in res.stderr, (args, res.stderr)


def test_a_killed_runs_staging_directory_is_removed_by_the_next_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A SIGKILLed run leaves .OUT.tmp-PID-xxxxxxxx beside --out; the next run into the
    same OUT removes those of dead processes, and nothing else."""
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    dead = child.pid
    stale = tmp_path / f".out.tmp-{dead}-0123abcd"
    stale.mkdir()
    (stale / "results.npz").write_bytes(b"partial")
    keep = [
        tmp_path / f".out.tmp-{os.getpid()}-0123abcd",  # a live process's (a run in progress)
        tmp_path / f".other.tmp-{dead}-0123abcd",  # another OUT's
        tmp_path / f".out.tmp-{dead}-notmine",  # not coopctl's naming
        tmp_path / f"out.tmp-{dead}-0123abcd",  # not hidden
    ]
    for p in keep:
        p.mkdir()
    target = tmp_path / "elsewhere"
    target.mkdir()
    (target / "precious").write_text("x")
    link = tmp_path / f".out.tmp-{dead}-fedcba98"
    link.symlink_to(target)
    out = tmp_path / "out"
    assert cli.main(["run", str(quick_file(tmp_path, 0.05)), "--no-plots", "--out", str(out)]) == 0
    assert not stale.exists()
    assert str(stale) in capsys.readouterr().err
    for p in keep:
        assert p.is_dir(), p
    assert link.is_symlink() and (target / "precious").exists()
    assert (out / "results.npz").exists()
    assert sorted(p.name for p in tmp_path.iterdir() if ".tmp-" in p.name) == sorted(
        [p.name for p in keep] + [link.name]
    )


def test_out_may_be_the_empty_current_directory_or_a_symlink_to_an_empty_one(tmp_path: Path, monkeypatch) -> None:
    # Both ran every run and then failed to publish (rmdir of "." and of a symlink),
    # writing nothing.
    quick = quick_file(tmp_path, 0.05)
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    assert cli.main(["run", str(quick), "--no-plots", "--quiet", "--out", "."]) == 0
    assert (here / "results.npz").is_file() and (here / "report.md").is_file()
    target = tmp_path / "target"
    target.mkdir()
    link = tmp_path / "link"
    link.symlink_to(target)
    assert cli.main(["run", str(quick), "--no-plots", "--quiet", "--out", str(link)]) == 0
    assert link.is_symlink() and (target / "results.npz").is_file()
    assert not [p for p in tmp_path.iterdir() if ".tmp-" in p.name]


GAINS_LAW = """
import coopctl


class Law:
    def __init__(self, system):
        self.pd = coopctl.Controller.pd(system)
        self.gains = {"kp": 1.0, "filter": None, "nested": {"a": 1}}

    def __call__(self, t, m, r):
        return self.pd.compute_from(m, r, 1e-3)
"""


def test_a_python_controllers_gains_of_any_kind_do_not_lose_the_run(tmp_path: Path) -> None:
    # A None or a dict among the gains made `coopctl run` fail after every run
    # (float(None) in the report), writing nothing.
    (tmp_path / "gains_any_law.py").write_text(GAINS_LAW)
    s = dataclasses.replace(scn.load(ROOT / "examples" / "pd_quick.toml"), duration=0.05,
                            controllers=(scn.ControllerSpec(kind="python", callable="gains_any_law:Law"),))
    path = tmp_path / "g.toml"
    path.write_text(s.to_toml())
    assert cli.main(["run", str(path), "--no-plots", "--quiet", "--out", str(tmp_path / "o")]) == 0
    report = (tmp_path / "o" / "report.md").read_text()
    assert "None" in report and "{'a': 1}" in report
    import numpy as np

    with np.load(tmp_path / "o" / "results.npz") as d:  # no pickle needed
        assert str(d["python/gains/filter"]) == "None" and float(d["python/gains/kp"]) == 1.0


@pytest.fixture(scope="module")
def printed_law_3s() -> scn.ScenarioResult:
    """The paper scenario's printed law over 3 s: it fails at about 2.7 s, before the
    hold phase (from 4 s), with x inside the settling band from about 2.2 s on."""
    s = dataclasses.replace(scn.Scenario.paper(), duration=3.0)
    s = dataclasses.replace(s, controllers=tuple(c for c in s.controllers if c.name in ("adaptive", "adaptive-robust")))
    return scn.run_scenario(s)


def test_the_metrics_table_writes_n_a_where_bench_control_does(printed_law_3s) -> None:
    """No hold phase (NaN) read "nan" in coopctl run's table and "n/a" in bench-control's."""
    from coopctl import cli

    table = cli.metrics_table(printed_law_3s)
    cells = [c.strip() for line in table[2:] for c in line.strip("|").split("|")]
    assert "nan" not in cells
    hold = [line for line in table if line.startswith("| hold RMS error")]
    assert hold and all(line.count("| n/a") == 2 for line in hold), hold


def test_a_failed_run_has_not_settled_in_the_table_or_the_npz(printed_law_3s, tmp_path: Path) -> None:
    """The core's settling time is the first time from which the error stays in the band
    until the last sample: the printed law's x was in it from about 2.2 s until it failed,
    so the report said it settled. A run that failed is reported as not settled."""
    from coopctl import cli

    from types import SimpleNamespace

    failed = next(r for r in printed_law_3s.runs if r.result.outcome == "failed")
    ok = next(r for r in printed_law_3s.runs if r.result.outcome == "completed")
    # Whatever the core gives a run that stopped (a core before 72b2a59 gave x 2.2 s),
    # coopctl reports it as not settled.
    for outcome in ("failed", "interrupted"):
        stopped = SimpleNamespace(outcome=outcome, metrics={"settling_time": np.array([2.172, np.nan, 0.5, 0.6])})
        assert np.isnan(cli.settling_times(stopped)).all()  # type: ignore[arg-type]
    table = cli.metrics_table(printed_law_3s)
    rows = [line for line in table if line.startswith("| settling time")]
    assert len(rows) == 4
    for line in rows:
        adaptive, printed = (c.strip() for c in line.strip("|").split("|")[1:])
        assert printed == "n/a", line
    np.testing.assert_array_equal(cli.settling_times(ok.result), ok.result.metrics["settling_time"])
    cli.write_npz(printed_law_3s, tmp_path)
    data = np.load(tmp_path / "results.npz")
    assert np.isnan(data[f"{failed.label}/metrics/settling_time"]).all()
    np.testing.assert_array_equal(data[f"{ok.label}/metrics/settling_time"], ok.result.metrics["settling_time"])


def failed_at_start_file(tmp_path: Path) -> Path:
    """The PD example with an adaptive law whose gains overflow its first update: that
    run fails at t = 0, with no plant step and no logged row."""
    s = dataclasses.replace(scn.load(ROOT / "examples" / "pd_quick.toml"), duration=0.05)
    boom = scn.ControllerSpec(kind="adaptive", label="boom", gains={"a": 1e160}, expect="fails")
    s = dataclasses.replace(s, controllers=(s.controllers[0], boom))
    path = tmp_path / "boom.toml"
    path.write_text(s.to_toml())
    return path


def test_a_run_without_a_step_has_no_peaks_in_the_table_or_the_results(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A run that failed at t = 0 read "peak torque 0", "peak |squeeze| 0" and "max
    constraint violation 0.00e+00": it has no such values (n/a; NaN in results.npz),
    while the completed run beside it keeps its numbers."""
    out = tmp_path / "out"
    assert cli.main(["run", str(failed_at_start_file(tmp_path)), "--out", str(out), "--no-plots"]) == 0
    table = {line.split(" | ")[0].lstrip("| "): line.strip(" |").split(" | ")[1:] for line in capsys.readouterr().out.splitlines() if line.startswith("| ")}
    assert table["outcome"][1].startswith("failed at t = 0.0000 s")
    for key in ("peak torque, largest joint [N m]", "peak torque per joint [N m]", "peak |squeeze| [N]", "max constraint violation [m, rad]"):
        pd, boom = table[key]
        assert boom == "n/a", (key, boom)
        assert pd != "n/a" and not pd.startswith("0"), (key, pd)
    data = np.load(out / "results.npz")
    assert int(data["boom/metrics/samples"]) == 0
    for key in ("peak_tau", "peak_squeeze", "max_violation"):
        assert np.all(np.isnan(data[f"boom/metrics/{key}"])), key
        assert np.all(np.isfinite(data[f"pd/metrics/{key}"])) and np.max(data[f"pd/metrics/{key}"]) > 0, key
