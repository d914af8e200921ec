"""Other systems: `DualArm.paper(...)` keywords, the PUMA-560 pair, the `[system]` table
of a scenario file and the new `[trajectory]` kinds."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import reference_frames

import coopctl
from coopctl import scenario as scn

ROOT = Path(__file__).resolve().parents[1]
PUMA_TOML = ROOT / "examples" / "puma_pair.toml"


def rpy(r: float, p: float, y: float) -> np.ndarray:
    cx, sx, cy, sy, cz, sz = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def pose(x: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rpy(*x[3:])
    t[:3, 3] = x[:3]
    return t


def dh_rows(arm: coopctl.Arm) -> list[tuple[float, float, float, float]]:
    return [(r.d, r.a, r.alpha, r.offset) for r in arm.dh]


def test_the_puma_pair_holds_the_plate_with_all_six_coordinates_free() -> None:
    s = coopctl.DualArm.paper(arm="puma560")
    assert s.free_coordinates == ["x", "y", "z", "roll", "pitch", "yaw"]
    assert s.payload.mass == 1.0
    x0 = s.reference_pose
    q = s.joints(x0)
    for arm, qi, g in zip(s.arms, q, s.grasps):
        # Independent forward kinematics (numpy DH products) of each tool in the world
        # against the object pose composed with the grasp.
        tool = arm.base @ reference_frames(dh_rows(arm), qi)[-1]
        np.testing.assert_allclose(tool, pose(x0) @ g, atol=1e-9)
        assert np.linalg.svd(arm.jacobian(qi), compute_uv=False).min() > 0.1
    # The 12 x 18 system Jacobian has full rank: 18 - 12 = 6 feasible object directions.
    assert np.linalg.matrix_rank(s.system_jacobian(*q, x0)) == 12
    assert s.feasible_velocities(*q, x0).shape == (6, 6)
    np.testing.assert_allclose(q[0], s.home[0], atol=0.1)


def test_paper_keywords_replace_one_part_each() -> None:
    p = coopctl.DualArm.paper()
    assert p.free_coordinates == ["x", "z", "roll", "pitch"]
    np.testing.assert_array_equal(p.home[0], [0.0, -1.3, -2.5, 2.2, 0.0])
    # plate_mass and plate_size: a uniform cuboid, inertia m (b^2 + c^2) / 12 etc.
    s = coopctl.DualArm.paper(plate_mass=1.0, plate_size=[0.3, 0.2, 0.01])
    a, b, c = 0.3, 0.2, 0.01
    np.testing.assert_allclose(np.diag(s.payload.inertia), np.array([b * b + c * c, a * a + c * c, a * a + b * b]) / 12.0)
    inertia = np.diag([0.01, 0.02, 0.025])
    np.testing.assert_array_equal(coopctl.DualArm.paper(plate_inertia=inertia).payload.inertia, inertia)
    # A base as [x, y, z, roll, pitch, yaw] or as a matrix is the same base.
    b2 = [0.5, 0.0, 0.0, 0.0, 0.0, math.pi]
    np.testing.assert_allclose(coopctl.DualArm.paper(base2=b2).arms[1].base, pose(np.array(b2)), atol=1e-15)
    np.testing.assert_allclose(coopctl.DualArm.paper(base2=pose(np.array(b2))).arms[1].base, p.arms[1].base, atol=1e-15)
    # The same arm as an Arm (a DH table) with the paper's home and reference pose is the paper system.
    own = coopctl.DualArm.paper(arm=coopctl.Arm.paper(), home=p.home, reference_pose=p.reference_pose)
    assert own.free_coordinates == p.free_coordinates
    np.testing.assert_allclose(own.parameters(), p.parameters())
    # Moving robot 2 moves its joints at the same object pose.
    moved = coopctl.DualArm.paper(base2=[0.52, 0.0, 0.0, 0.0, 0.0, math.pi])
    assert not np.allclose(moved.joints(p.reference_pose)[1], p.joints(p.reference_pose)[1])


@pytest.mark.parametrize(
    ("kwargs", "where"),
    [
        ({"arm": "ur5"}, "arm: unknown arm preset"),
        ({"plate_mass": -1.0}, "plate_mass:"),
        ({"plate_size": [0.1, 0.0, 0.01]}, "plate_size:"),
        ({"payload": coopctl.Payload.paper(), "plate_mass": 1.0}, "payload:"),
        ({"arm": coopctl.Arm.puma560()}, "home: is required"),
        ({"arm": coopctl.Arm.puma560(), "home": (np.zeros(6), np.zeros(6))}, "reference_pose: is required"),
        ({"base1": np.zeros(3)}, "base1"),
    ],
)
def test_paper_keyword_errors_name_the_keyword(kwargs: dict[str, object], where: str) -> None:
    with pytest.raises(ValueError) as info:
        coopctl.DualArm.paper(**kwargs)  # type: ignore[arg-type]
    assert where in str(info.value), str(info.value)


def test_a_puma_pair_carrying_a_1kg_cuboid_runs_from_toml_alone(tmp_path: Path) -> None:
    s = scn.load(PUMA_TOML)
    assert s.system_spec.arm == "puma560" and s.system_spec.plate_mass == 1.0
    assert scn.loads(s.to_toml()) == s
    # The file's written-out geometry is the preset's.
    system, preset = scn.build_system(s), coopctl.DualArm.paper(arm="puma560")
    for a, b in zip(system.grasps, preset.grasps):
        np.testing.assert_allclose(a, b, atol=1e-12)
    proc = subprocess.run(
        [sys.executable, "-m", "coopctl", "run", str(PUMA_TOML), "--no-plots", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300, check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with np.load(tmp_path / "results.npz") as npz:
        for c in s.controllers:
            assert list(npz[f"{c.name}/columns/xi"]) == ["x", "y", "z", "roll", "pitch", "yaw"]
            assert npz[f"{c.name}/t"][-1] == pytest.approx(s.duration)
            assert npz[f"{c.name}/q1"].shape[1] == 6
    assert "completed" in proc.stdout and "failed" not in proc.stdout


SYS_BASE = """
[trajectory]
start = [0.12, 0.0, 0.2, 0.15, 0.0, 0.0]
end = [0.15, 0.0, 0.1, 0.3, 0.1, 0.0]
[[controllers]]
kind = "pd"
"""


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ('[system]\narm = "ur5"\n', "[system] arm: unknown arm 'ur5'"),
        ("[system]\nbase3 = [0, 0, 0, 0, 0, 0]\n", "[system] base3"),
        ("[system.plate]\nmass = -1.0\n", "[system.plate] mass"),
        ("[system.plate]\nsize = [0.1, 0.1]\n", "[system.plate] size"),
        ("[system]\nhome1 = [0, 0, 0, 0, 0]\n", "[system] home2"),
        ("[system]\nhome1 = [0, 0, 0]\nhome2 = [0, 0, 0]\n", "[system] home1"),
        ("[system]\nreference_pose = [0.9, 0.0, 0.2, 0.0, 0.0, 0.0]\n", "[system] reference_pose"),
        ("[system]\nbase2 = [3.0, 0.0, 0.0, 0.0, 0.0, 3.14159]\n", "[system] reference_pose"),
        ('[system]\narm = "dh"\n', "[system] dh"),
        ("[[system.dh]]\nd = 0.1\na = 0.2\nalpha = 0.0\n", "[system] links"),
        ("[system.plate]\ninertia = [0.01, 0.01, 0.5]\n", "[system] plate.inertia"),
    ],
)
def test_system_table_errors_name_file_section_and_key(text: str, where: str) -> None:
    with pytest.raises(scn.ScenarioError) as info:
        scn.loads(SYS_BASE + text, source="s.toml")
    msg = str(info.value)
    assert msg.startswith("s.toml: ") and where in msg, msg


def test_a_dh_table_in_toml_is_the_arm_it_describes() -> None:
    arm = coopctl.Arm.paper()
    p = coopctl.DualArm.paper()
    rows = "".join(f"[[system.dh]]\nd = {r.d!r}\na = {r.a!r}\nalpha = {r.alpha!r}\n" for r in arm.dh)
    links = "".join(
        f"[[system.links]]\nmass = {lk.mass!r}\ncom = {list(map(float, lk.com))}\ninertia = {[list(map(float, r)) for r in lk.inertia]}\n"
        for lk in arm.links
    )
    text = (
        SYS_BASE
        + f"[system]\nhome1 = {list(map(float, p.home[0]))}\nhome2 = {list(map(float, p.home[1]))}\n"
        + f"reference_pose = {list(map(float, p.reference_pose))}\n"
        + rows
        + links
    )
    s = scn.loads(text)
    assert s.system_spec.arm == "dh" and len(s.system_spec.dh) == 5
    assert scn.loads(s.to_toml()) == s
    system = scn.build_system(s)
    assert system.free_coordinates == p.free_coordinates
    np.testing.assert_allclose(system.parameters(), p.parameters(), rtol=1e-15)
    np.testing.assert_allclose(system.joints(p.reference_pose)[1], p.joints(p.reference_pose)[1], atol=1e-12)


def test_an_own_arms_table_errors_name_the_table_and_its_row() -> None:
    arm = coopctl.Arm.paper()
    p = coopctl.DualArm.paper()
    rows = "".join(f"[[system.dh]]\nd = {r.d!r}\na = {r.a!r}\nalpha = {r.alpha!r}\n" for r in arm.dh)

    def links(bad_inertia_at: int | None = None) -> str:
        out = ""
        for i, lk in enumerate(arm.links):
            inertia = [0.01, -0.01, 0.01] if i == bad_inertia_at else [list(map(float, r)) for r in lk.inertia]
            out += f"[[system.links]]\nmass = {lk.mass!r}\ncom = {list(map(float, lk.com))}\ninertia = {inertia}\n"
        return out

    head = (SYS_BASE + f"[system]\nhome1 = {list(map(float, p.home[0]))}\nhome2 = {list(map(float, p.home[1]))}\n"
            + f"reference_pose = {list(map(float, p.reference_pose))}\n")
    with pytest.raises(scn.ScenarioError, match=r"\[system\.links #3\] inertia: must be positive definite"):
        scn.loads(head + rows + links(bad_inertia_at=2))
    with pytest.raises(scn.ScenarioError, match=r"\[system\] arm: is 'paper' but \[\[system\.links\]\] tables are given"):
        scn.loads(head.replace("[system]\n", '[system]\narm = "paper"\n') + links())


def test_robot_2_of_its_own_and_joint_limits_in_toml() -> None:
    """``arm2`` / ``[[system.dh2]]`` / ``[[system.links2]]`` give robot 2 another arm (here
    the paper arm with 30 % heavier links), and ``lower``/``upper`` on the DH rows give an
    arm its joint limits: the built system is the one described."""
    arm = coopctl.Arm.paper()
    p = coopctl.DualArm.paper()
    q1 = [float(q) for q in p.joints(p.reference_pose)[0]]
    rows = "".join(
        f"[[system.dh]]\nd = {r.d!r}\na = {r.a!r}\nalpha = {r.alpha!r}\nlower = {q - 1.0!r}\nupper = {q + 1.0!r}\n"
        for r, q in zip(arm.dh, q1)
    )
    rows2 = "".join(f"[[system.dh2]]\nd = {r.d!r}\na = {r.a!r}\nalpha = {r.alpha!r}\n" for r in arm.dh)

    def links(suffix: str, scale: float) -> str:
        return "".join(
            f"[[system.links{suffix}]]\nmass = {scale * lk.mass!r}\ncom = {list(map(float, lk.com))}\n"
            f"inertia = {[list(map(float, scale * np.asarray(r))) for r in lk.inertia]}\n"
            for lk in arm.links
        )

    head = (SYS_BASE + f"[system]\nhome1 = {list(map(float, p.home[0]))}\nhome2 = {list(map(float, p.home[1]))}\n"
            + f"reference_pose = {list(map(float, p.reference_pose))}\n")
    s = scn.loads(head + rows + links("", 1.0) + rows2 + links("2", 1.3))
    assert s.system_spec.arm2 == "dh" and s.system_spec.dh[0].lower == q1[0] - 1.0
    assert scn.loads(s.to_toml()) == s
    system = scn.build_system(s)
    r1, r2 = system.arms
    assert r1.limits == [(q - 1.0, q + 1.0) for q in q1] and r2.limits is None
    ours, paper = system.parameters(), p.parameters()
    n = 10 * len(arm.dh)
    np.testing.assert_allclose(ours[:n], paper[:n], rtol=1e-15)  # robot 1: the paper arm
    np.testing.assert_allclose(ours[n:2 * n], 1.3 * paper[n:2 * n], rtol=1e-14)  # robot 2: 30 % heavier
    np.testing.assert_allclose(ours[2 * n:], paper[2 * n:], rtol=1e-15)  # the plate
    assert "robot 2 of a 5-joint DH arm" in s.system_spec.describe()
    run = scn.run_scenario(dataclasses.replace(s, duration=0.05)).runs[0]
    assert run.result.outcome == "completed"
    # Two different arms need the branch references, as an arm of one's own does.
    with pytest.raises(scn.ScenarioError, match=r"\[system\] home"):
        scn.loads(SYS_BASE + '[system]\narm2 = "puma560"\n')
    with pytest.raises(scn.ScenarioError, match=r"\[system\.dh #2\] upper: give lower and upper together"):
        scn.loads(head + rows.replace(f"upper = {q1[1] + 1.0!r}", "", 1) + links("", 1.0))  # row 2 without upper


def test_via_and_sampled_trajectories_in_toml_round_trip_and_run() -> None:
    start, mid, end = [0.12, 0.0, 0.2, 0.15, 0.0, 0.0], [0.14, 0.0, 0.18, 0.2, 0.05, 0.0], [0.15, 0.0, 0.1, 0.3, 0.1, 0.0]
    via = f'[trajectory]\nkind = "via"\npoints = [{start}, {mid}, {end}]\ntimes = [0.0, 0.2, 0.5]\n[[controllers]]\nkind = "pd"\n'
    s = dataclasses.replace(scn.loads(via), duration=0.3)
    assert s.trajectory.start == tuple(start)
    assert scn.loads(s.to_toml()) == s
    system = scn.build_system(s)
    path = scn.build_trajectory(s, system)
    np.testing.assert_allclose(path.sample(0.2)[0], np.asarray(mid)[system.free_indices], atol=1e-12)
    assert scn.run_scenario(s).runs[0].result.outcome == "completed"
    t = [0.0, 0.25, 0.5]
    xi = [[float(v) for v in np.asarray(p)[[0, 2, 3, 4]]] for p in (start, mid, end)]
    sampled = f'[trajectory]\nkind = "sampled"\nstart = {start}\nt = {t}\nxi = {xi}\n[[controllers]]\nkind = "pd"\n'
    s2 = dataclasses.replace(scn.loads(sampled), duration=0.3)
    assert scn.loads(s2.to_toml()) == s2
    np.testing.assert_allclose(scn.build_trajectory(s2, system).sample(0.25)[0], xi[1], atol=1e-12)
    assert scn.run_scenario(s2).runs[0].result.outcome == "completed"
    # Poses as rows: the start is the first row.
    s3 = scn.loads(sampled.replace(f"start = {start}\n", "").replace(f"xi = {xi}", f"xi = {[start, mid, end]}"))
    assert s3.trajectory.start == tuple(start)
    with pytest.raises(scn.ScenarioError, match=r"\[trajectory\] start"):
        scn.loads(sampled.replace(f"start = {start}\n", ""))
    with pytest.raises(scn.ScenarioError, match=r"\[trajectory\] end: is not a key of a via"):
        scn.loads(via.replace("times", f"end = {end}\ntimes"))


def test_init_writes_a_commented_template_that_loads_and_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from coopctl import cli

    path = tmp_path / "mine.toml"
    assert cli.main(["init", str(path)]) == 0
    text = path.read_text()
    assert text.count("#") > 20 and "[system]" in text and "[[controllers]]" in text
    s = scn.load(path)
    assert scn.loads(s.to_toml()) == s
    assert cli.main(["init", str(path)]) == 2  # refuses to overwrite
    assert "exists" in capsys.readouterr().err
    proc = subprocess.run(
        [sys.executable, "-m", "coopctl", "run", str(path), "--no-plots", "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=300, check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_template_header_names_the_keys_a_quintic_path_needs() -> None:
    """The template's first lines say what is required; quintic, its (default) kind,
    needs end as well as start, and the reader says so."""
    from coopctl import cli

    text = cli.shipped_scenarios()["template"].read_text()
    header = text.split("\n[scenario]")[0]
    assert "start and end for quintic" in header
    no_end = "\n".join(line for line in text.splitlines() if not line.startswith("end = "))
    with pytest.raises(scn.ScenarioError, match=r"\[trajectory\] end: is required for a quintic"):
        scn.loads(no_end)


def test_show_prints_the_shipped_scenarios(capsys: pytest.CaptureFixture[str]) -> None:
    from coopctl import bench_control, cli

    assert cli.main(["show", "paper"]) == 0
    assert capsys.readouterr().out == (ROOT / "examples" / "paper.toml").read_text()
    case = bench_control.case_files()[0]
    assert cli.main(["show", case.stem]) == 0
    assert capsys.readouterr().out == case.read_text()
    assert cli.main(["show", "nope"]) == 2
    assert "known: paper, template" in capsys.readouterr().err


def test_per_robot_arguments_take_any_pair_and_name_themselves() -> None:
    """``arms``, ``grasps``, ``home`` and ``seeds`` take a tuple, a list or a two-row
    array alike; a wrong count or type names the argument."""
    p = coopctl.DualArm.paper()
    a1, a2 = p.arms
    built = coopctl.DualArm(arms=[a1, a2], payload=p.payload, grasps=list(p.grasps), home=np.array(p.home),
                            reference_pose=p.reference_pose)
    np.testing.assert_array_equal(built.parameters(), p.parameters())
    assert built.free_coordinates == p.free_coordinates
    by_tuple, by_list = p.joints(p.reference_pose, seeds=p.home), p.joints(p.reference_pose, seeds=list(p.home))
    for a, b in zip(by_tuple, by_list):
        np.testing.assert_array_equal(a, b)
    kw = dict(payload=p.payload, grasps=p.grasps, home=p.home, reference_pose=p.reference_pose)
    with pytest.raises(ValueError, match=r"^arms: expected two values, one per robot, got 3"):
        coopctl.DualArm(arms=[a1, a2, a1], **kw)
    with pytest.raises(TypeError, match=r"^arms\[1\]: expected a coopctl.Arm, got int"):
        coopctl.DualArm(arms=(a1, 3), **kw)
    with pytest.raises(ValueError, match=r"^seeds: expected two values, one per robot, got 5"):
        p.joints(p.reference_pose, seeds=p.home[0])
    with pytest.raises(TypeError, match=r"^home: expected two values"):
        coopctl.DualArm.paper(home="ab")


def test_a_plate_is_given_by_its_size_or_its_inertia_and_grasps_as_either_pose_form() -> None:
    with pytest.raises(ValueError, match=r"^plate_inertia: give plate_size \(a uniform cuboid\) or plate_inertia, not both"):
        coopctl.DualArm.paper(plate_size=[0.2, 0.1, 0.01], plate_inertia=np.diag([1e-4, 1e-4, 2e-4]))
    with pytest.raises(scn.ScenarioError, match=r"\[system\] plate.inertia: give plate_size"):
        scn.loads(SYS_BASE + "[system.plate]\nsize = [0.2, 0.1, 0.01]\ninertia = [1e-4, 1e-4, 2e-4]\n")
    # The paper's grasps as [x, y, z, roll, pitch, yaw] (R = Rz(yaw) Ry(pitch) Rx(roll)):
    # approach axes along the plate's x axis, tool x along its z axis.
    p = coopctl.DualArm.paper()
    as_coordinates = [[-0.08, 0, 0, 0, -np.pi / 2, np.pi], [0.08, 0, 0, 0, -np.pi / 2, 0]]
    built = coopctl.DualArm(grasps=as_coordinates, arms=p.arms, payload=p.payload, home=p.home, reference_pose=p.reference_pose)
    for got, want in zip(built.grasps, p.grasps):
        np.testing.assert_allclose(got, want, atol=1e-15)


def _rigid_pair(n1: int, n2: int, seed: int = 0) -> dict[str, object]:
    """Two random arms of n1 and n2 joints whose tools meet at a common pose: the
    arguments of a `DualArm` (grasps at the object frame)."""
    rng = np.random.default_rng(seed)
    link = coopctl.Link(mass=1.0, com=[0, 0, 0], inertia=np.eye(3) * 0.01)

    def arm(n: int) -> coopctl.Arm:
        dh = [coopctl.DH(d=rng.uniform(-0.3, 0.3), a=rng.uniform(0.1, 0.3), alpha=rng.uniform(-3, 3)) for _ in range(n)]
        return coopctl.Arm(dh=dh, links=[link] * n)

    a1, a2 = arm(n1), arm(n2)
    q1, q2 = rng.uniform(-1, 1, n1), rng.uniform(-1, 1, n2)
    t0 = a1.fk(q1)
    a2 = a2.with_base(t0 @ np.linalg.inv(a2.fk(q2)))
    r = t0[:3, :3]
    x0 = [*t0[:3, 3], math.atan2(r[2, 1], r[2, 2]), -math.asin(r[2, 0]), math.atan2(r[1, 0], r[0, 0])]
    return dict(arms=(a1, a2), payload=coopctl.Payload.paper(), grasps=(np.eye(4), np.eye(4)), home=(q1, q2), reference_pose=x0)


@pytest.mark.parametrize("n1,n2", [(3, 3), (2, 4), (1, 5), (2, 2)])
def test_arms_that_hold_the_plate_rigidly_are_refused_with_the_count(n1: int, n2: int) -> None:
    # n1 + n2 <= 6 leaves the plate no freedom: an SVD of an empty null space panicked
    # (a PanicException, which `except Exception` does not catch).
    with pytest.raises(coopctl.UnsupportedError, match=rf"robot 1 \({n1} joints\) and robot 2 \({n2} joints\) hold the plate rigidly: {n1} \+ {n2} - 6 = {n1 + n2 - 6} degrees of freedom"):
        coopctl.DualArm(**_rigid_pair(n1, n2))


def test_an_arm_of_more_than_six_joints_is_refused_as_redundant() -> None:
    # Both Jacobians have rank 6: the 7-joint arm is redundant, not rank deficient.
    with pytest.raises(coopctl.UnsupportedError, match=r"robot 1 \(arm\) has 7 joints: .*self-motion.*redundant arms are not supported"):
        coopctl.DualArm(**_rigid_pair(7, 6))
    # and a pair the count admits builds, with n1 + n2 - 6 free coordinates
    assert len(coopctl.DualArm(**_rigid_pair(4, 5)).free_coordinates) == 3


def test_gimbal_lock_is_refused_where_rates_are_roundoff() -> None:
    # At pitch = pi/2, cos(pitch) is 6e-17, not 0: an exact-zero test never fired, and the
    # roll and yaw accelerations came back as 1e17 rad/s^2.
    s = coopctl.DualArm.paper(arm="puma560")
    x = np.array(s.reference_pose)
    x[4] = np.pi / 2
    p = coopctl.Plant(s, x)
    with pytest.raises(coopctl.SingularityError, match=r"roll-pitch-yaw rates are undefined at pitch = \+-pi/2 \(pitch = 1\.57"):
        p.object_acceleration(np.zeros(6), np.zeros(6))
    with pytest.raises(coopctl.SingularityError, match=r"object model: roll-pitch-yaw rates are undefined"):
        s.object_model(x, np.zeros(6))
    # Near it the rates are defined: the given rates come back through E and E^-1, and
    # the (large: 1/cos pitch) accelerations agree with a finite difference of them.
    x[4] = np.pi / 2 - 1e-3
    xd = np.array([0.0, 0.0, 0.0, 0.3, 0.2, -0.1])
    p = coopctl.Plant(s, x, xd)
    np.testing.assert_allclose(p.state["x0_dot"], xd, atol=1e-6)
    acc = p.object_acceleration(np.zeros(6), np.zeros(6))
    h = 1e-7
    p.step(np.zeros(6), np.zeros(6), h)
    fd = (p.state["x0_dot"] - xd) / h
    assert np.abs(acc[3:]).max() > 1e3
    np.testing.assert_allclose(fd, acc, rtol=1e-3, atol=1e-2 * np.abs(acc).max() * 1e-2)


def test_gravity_is_the_systems_and_each_arm_reads_it_back() -> None:
    with pytest.raises(ValueError, match=r"^dual arm: gravity: is the magnitude"):
        coopctl.DualArm.paper().with_gravity(-9.81)
    s = coopctl.DualArm.paper().with_gravity(3.7)
    assert [a.gravity_acceleration for a in s.arms] == [3.7, 3.7]
    assert coopctl.Arm.paper().gravity_acceleration == 9.81
    # the arm's gravity torque is the one of that g: g(q) scales with it
    q = np.array([0.1, -0.4, 0.9, 0.3, 0.2])
    np.testing.assert_allclose(s.arms[0].gravity(q), coopctl.Arm.paper().gravity(q) * 3.7 / 9.81, rtol=1e-12, atol=1e-15)


def test_a_pair_whose_dependent_coordinates_move_follows_a_path_on_the_manifold() -> None:
    # A paper arm facing a PUMA: y is dependent and sways as yaw turns. The path check
    # and the pose-based trajectories held y at its start, off the manifold: a yaw path
    # failed its check at t = 0.01 s, and an exact end pose was refused.
    paper, puma = coopctl.DualArm.paper(), coopctl.DualArm.paper(arm="puma560")
    s = coopctl.DualArm.paper(arm2="puma560", home=(paper.home[0], puma.home[1]), reference_pose=paper.reference_pose)
    assert s.free_coordinates == ["x", "z", "roll", "pitch", "yaw"]
    x0 = np.array(s.reference_pose)
    xi_end = x0[s.free_indices] + [0, 0, 0, 0, 0.05]
    end = s.object_model(xi_end, np.zeros(5)).x0
    assert abs(end[1] - x0[1]) > 1e-3  # y moves with yaw
    for path in (coopctl.Trajectory.quintic(x0[s.free_indices], xi_end, 1.0), coopctl.Trajectory.quintic(x0, end, 1.0, system=s)):
        r = coopctl.simulate(coopctl.Plant(s, x0), coopctl.Controller.computed_torque(s), path, duration=1.2)
        assert r.outcome == "completed", r.error
        # computed torque on the exact model tracks, and the plate ends where the
        # closed chain puts it (an independent completion: object_model)
        assert np.abs(r.error_history).max() < 1e-4
        np.testing.assert_allclose(r.x0[-1], end, atol=1e-5)
    # an end pose off the manifold is refused, naming the coordinate and where it would be
    bad = end.copy()
    bad[1] += 0.01
    with pytest.raises(coopctl.InfeasibleError, match=rf"\[start, end\]\[1\]: y is 0\.016.*closed chain puts it at {end[1]:.6f}"):
        coopctl.Trajectory.quintic(x0, bad, 1.0, system=s)
    with pytest.raises(coopctl.InfeasibleError, match=r"points\[2\]: y is"):
        coopctl.Trajectory.via([x0, end, bad], [0.0, 1.0, 2.0], system=s)
    # a pickled system keeps the property
    import pickle

    s2 = pickle.loads(pickle.dumps(s))
    with pytest.raises(coopctl.InfeasibleError, match=r"closed chain puts it at"):
        coopctl.Trajectory.quintic(x0, bad, 1.0, system=s2)
    # and the paper pair, whose y and yaw stay 0, keeps its plain rule
    with pytest.raises(coopctl.InfeasibleError, match=r"y is not a free coordinate of this system"):
        coopctl.Trajectory.quintic(paper.reference_pose, np.array(paper.reference_pose) + [0, 0.01, 0, 0, 0, 0], 1.0, system=paper)


def test_a_start_velocity_of_a_swaying_pair_is_completed_as_the_message_says() -> None:
    paper, puma = coopctl.DualArm.paper(), coopctl.DualArm.paper(arm="puma560")
    s = coopctl.DualArm.paper(arm2="puma560", home=(paper.home[0], puma.home[1]), reference_pose=paper.reference_pose)
    x0 = np.array(s.reference_pose)
    xi, xi_dot = x0[s.free_indices], np.array([0.0, 0.0, 0.0, 0.0, 0.2])
    naive = np.zeros(6)
    naive[s.free_indices] = xi_dot  # y's rate left at 0
    with pytest.raises(coopctl.InfeasibleError, match=r"free coordinates \(x, z, roll, pitch, yaw\) and the dependent rates follow from them: .*object_model\(xi, xi_dot\)\.velocity\[-6:\]"):
        coopctl.Plant(s, x0, naive)
    v = s.object_model(xi, xi_dot).velocity[-6:]
    assert abs(v[1]) > 1e-3  # y does sway
    p = coopctl.Plant(s, x0, v)
    np.testing.assert_allclose(p.state["x0_dot"], v, atol=1e-12)


def _swaying_pair(**arm_kwargs: object) -> coopctl.DualArm:
    paper, puma = coopctl.DualArm.paper(), coopctl.DualArm.paper(arm="puma560")
    return coopctl.DualArm.paper(home=(paper.home[0], puma.home[1]), reference_pose=paper.reference_pose, arm2="puma560", **arm_kwargs)


def test_the_scene_of_a_swaying_pairs_via_path_ends_on_the_closed_chain(tmp_path: Path) -> None:
    # The end panel filled y from the start: an off-chain pose the arms could not take,
    # and `coopctl run` lost every run's files on it.
    s = _swaying_pair()
    assert s.dependent_coordinates_move and not coopctl.DualArm.paper().dependent_coordinates_move
    x0 = np.array(s.reference_pose)
    xi_end = x0[s.free_indices] + [0.02, -0.03, 0.1, 0.1, 0.3]
    end = s.object_model(xi_end, np.zeros(5)).x0
    paper, puma = coopctl.DualArm.paper(), coopctl.DualArm.paper(arm="puma560")
    spec = scn.SystemSpec(arm2="puma560", home1=tuple(paper.home[0]), home2=tuple(puma.home[1]), reference_pose=tuple(x0))
    base = dataclasses.replace(scn.Scenario.paper(), system_spec=spec, duration=2.5, disturbance=0.0, uncertainty=scn.Uncertainty(), initial_error=(0.0,) * 6,
                               controllers=(scn.ControllerSpec(kind="computed_torque"),))
    via = dataclasses.replace(base, trajectory=scn.TrajectorySpec(start=tuple(x0), kind="via", points=(tuple(x0), tuple(end)), times=(0.0, 2.0)))
    system = scn.build_system(via)
    np.testing.assert_allclose(scn.path_pose(via, system, scn.build_trajectory(via, system), 2.0), end, atol=1e-9)
    result = scn.run_scenario(via)
    assert result.runs[0].result.outcome == "completed"
    np.testing.assert_allclose(result.runs[0].result.x0[-1], end, atol=1e-4)
    from coopctl import plots

    paths = plots.write_figures(result, tmp_path)
    assert any(p.name == "scene.png" for p in paths)


def test_a_swaying_pairs_path_check_keeps_the_joint_limits() -> None:
    # Newton's completion knew no limits: a run ended at q1[0] = 1.0 against 0.5.
    a = coopctl.Arm.paper()
    limited = coopctl.Arm(dh=a.dh, links=a.links, limits=[(-0.5, 0.5)] + [(-6.28, 6.28)] * 4)
    s = _swaying_pair(arm=limited)
    x0 = np.array(s.reference_pose)
    xi0 = x0[s.free_indices]
    xi1 = xi0.copy()
    xi1[4] = 1.0
    with pytest.raises(coopctl.InfeasibleError, match=r"at t = [0-9.]+ s of the path \(x0 = .*\): .*joint 1 at 0\.5[0-9]* rad leaves its limits \[-0\.5, 0\.5\]"):
        coopctl.simulate(coopctl.Plant(s, x0), coopctl.Controller.adaptive(s), coopctl.Trajectory.quintic(xi0, xi1, 2.0), duration=2.5)


def test_a_path_into_gimbal_lock_is_refused_before_the_first_step() -> None:
    s = coopctl.DualArm.paper(arm="puma560")
    x0 = np.array(s.reference_pose)
    end = x0.copy()
    end[4] = np.pi / 2
    with pytest.raises(coopctl.SingularityError, match=r"trajectory check: at t = 1\.0000 s of the path .*roll-pitch-yaw rates are undefined"):
        coopctl.simulate(coopctl.Plant(s, x0), coopctl.Controller.pd(s), coopctl.Trajectory.quintic(x0, end, 1.0), duration=1.5)


def test_a_swaying_pairs_path_out_of_reach_names_the_arm_and_its_reach() -> None:
    # Newton's "did not converge" said neither which arm nor why.
    s = _swaying_pair()
    x0 = np.array(s.reference_pose)
    xi0 = x0[s.free_indices]
    with pytest.raises(coopctl.UnreachableError, match=r"^robot1 at t = [0-9.]+ s of the path \(x0 = .*\): pose out of reach: .*the arm reaches"):
        coopctl.simulate(coopctl.Plant(s, x0), coopctl.Controller.pd(s), coopctl.Trajectory.quintic(xi0, xi0 + [0, 0.6, 0, 0, 0], 1.0), duration=1.0)
