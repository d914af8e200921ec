"""Bad input is rejected at the Python edge with the right exception type and a message
that names the argument (and for models, the field and link); no panic, no silent NaN."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import error_text

import coopctl

PAPER_DH = [
    (0.125, 0.0, -math.pi / 2),
    (0.0, 0.200, 0.0),
    (0.0, 0.200, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.148, 0.0, 0.0),
]


def paper_dh(**override: float) -> list[coopctl.DH]:
    """Table 1 rows; `override` as e.g. d3=nan replaces one field of one row."""
    rows = []
    for k, (d, a, alpha) in enumerate(PAPER_DH, start=1):
        f = {"d": d, "a": a, "alpha": alpha, "offset": 0.0}
        for key, value in override.items():
            if key.endswith(str(k)):
                f[key[:-1]] = value
        rows.append(coopctl.DH(**f))
    return rows


def paper_links(link: int | None = None, **fields: object) -> list[coopctl.Link]:
    """The preset's links, with `fields` of link number `link` (1-based) replaced."""
    out = []
    for k, l in enumerate(coopctl.Arm.paper().links, start=1):
        f: dict[str, object] = {"mass": l.mass, "com": l.com, "inertia": l.inertia}
        if k == link:
            f.update(fields)
        out.append(coopctl.Link(**f))  # type: ignore[arg-type]
    return out


# ---------------------------------------------------------------- array arguments


@pytest.mark.parametrize(
    "q, fragment",
    [
        ([0.0] * 4, "shape (5,)"),
        ([0.0] * 6, "shape (5,)"),
        (np.zeros((5, 1)), "shape (5,)"),
        (np.zeros((1, 5)), "shape (5,)"),
        (3.0, "shape (5,)"),
        ([0.0, 0.0, math.nan, 0.0, 0.0], "q[2]"),
        ([0.0, 0.0, 0.0, math.inf, 0.0], "q[3]"),
        ([-math.inf, 0.0, 0.0, 0.0, 0.0], "q[0]"),
    ],
)
@pytest.mark.parametrize("method", ["fk", "frames", "jacobian"])
def test_bad_q_is_a_value_error_naming_q(method: str, q: object, fragment: str) -> None:
    with pytest.raises(ValueError) as info:
        getattr(coopctl.Arm.paper(), method)(q)
    text = error_text(info.value)
    assert text.startswith("q"), text
    assert fragment in text


@pytest.mark.parametrize("q", ["abcde", ["a", "b", "c", "d", "e"], [1j] * 5, {"q": 1}])
def test_non_numeric_q_is_a_type_error_naming_q(q: object) -> None:
    with pytest.raises(TypeError) as info:
        coopctl.Arm.paper().fk(q)
    assert error_text(info.value).startswith("q:")


def test_jacobian_dot_qd_names_the_bad_argument() -> None:
    arm = coopctl.Arm.paper()
    with pytest.raises(ValueError, match=r"^qd: expected shape \(5,\), got shape \(4,\)"):
        arm.jacobian_dot_qd([0.0] * 5, [0.0] * 4)
    with pytest.raises(ValueError, match=r"^qd\[1\] is not finite"):
        arm.jacobian_dot_qd([0.0] * 5, [0.0, math.nan, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"^q: "):
        arm.jacobian_dot_qd([0.0] * 3, [0.0] * 5)


def test_a_failed_call_leaves_the_arm_usable() -> None:
    arm = coopctl.Arm.paper()
    before = arm.fk([0.1, 0.2, 0.3, 0.4, 0.5])
    with pytest.raises(ValueError):
        arm.fk([math.nan] * 5)
    np.testing.assert_array_equal(arm.fk([0.1, 0.2, 0.3, 0.4, 0.5]), before)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"d": "x", "a": 0.0, "alpha": 0.0}, "d"),
        ({"d": 0.0, "a": None, "alpha": 0.0}, "a"),
        ({"d": 0.0, "a": 0.0, "alpha": [1.0]}, "alpha"),
    ],
)
def test_non_numeric_dh_field_is_a_type_error_naming_it(kwargs: dict[str, object], name: str) -> None:
    with pytest.raises(TypeError) as info:
        coopctl.DH(**kwargs)  # type: ignore[arg-type]
    assert str(info.value).startswith(f"{name}: ")


def test_link_arrays_are_checked_by_name() -> None:
    with pytest.raises(ValueError, match=r"^com: expected shape \(3,\)"):
        coopctl.Link(mass=1.0, com=[0.0, 0.0], inertia=np.eye(3))
    with pytest.raises(ValueError, match=r"^inertia: expected shape \(3, 3\)"):
        coopctl.Link(mass=1.0, com=[0.0, 0.0, 0.0], inertia=np.ones(3))
    with pytest.raises(ValueError, match=r"^com\[1\] is not finite"):
        coopctl.Link(mass=1.0, com=[0.0, math.nan, 0.0], inertia=np.eye(3))
    with pytest.raises(TypeError, match=r"^inertia:"):
        coopctl.Link(mass=1.0, com=[0.0, 0.0, 0.0], inertia="eye")
    with pytest.raises(TypeError) as info:
        coopctl.Link(mass="heavy", com=[0.0, 0.0, 0.0], inertia=np.eye(3))  # type: ignore[arg-type]
    assert str(info.value).startswith("mass: ")


# ---------------------------------------------------------------- model fields


def test_the_helpers_build_a_valid_arm() -> None:
    # Guards the tests below: each of them changes exactly one field of a valid arm.
    arm = coopctl.Arm(dh=paper_dh(), links=paper_links())
    np.testing.assert_allclose(arm.fk([0.0] * 5), coopctl.Arm.paper().fk([0.0] * 5), atol=0)


@pytest.mark.parametrize(
    "link, fields, field",
    [
        (2, {"mass": -1.6}, "mass"),
        (1, {"mass": 0.0}, "mass"),
        (3, {"mass": math.nan}, "mass"),
        (5, {"mass": math.inf}, "mass"),
        (4, {"inertia": np.diag([0.04, 0.04, -0.01])}, "inertia"),
        (2, {"inertia": np.zeros((3, 3))}, "inertia"),
        (1, {"inertia": np.diag([1.0, 0.2, 0.2])}, "inertia"),  # 1.0 > 0.2 + 0.2
        (3, {"inertia": np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])}, "inertia"),
    ],
)
def test_bad_link_is_a_value_error_naming_field_and_link(link: int, fields: dict[str, object], field: str) -> None:
    # Refused where the link is made (the line that makes it says which), as a Payload is.
    with pytest.raises(ValueError) as info:
        coopctl.Arm(dh=paper_dh(), links=paper_links(link, **fields))
    text = error_text(info.value)
    assert text.startswith(f"Link: {field}: "), text


def test_triangle_inequality_message_says_why() -> None:
    with pytest.raises(ValueError, match="triangle inequality"):
        coopctl.Arm(dh=paper_dh(), links=paper_links(1, inertia=np.diag([1.0, 0.2, 0.2])))


def test_non_positive_definite_message_says_why() -> None:
    with pytest.raises(ValueError, match="positive definite"):
        coopctl.Arm(dh=paper_dh(), links=paper_links(4, inertia=np.diag([0.04, 0.04, -0.01])))


@pytest.mark.parametrize(
    "override, field, link",
    [
        ({"d3": math.nan}, "d", 3),
        ({"a2": math.inf}, "a", 2),
        ({"alpha5": math.nan}, "alpha", 5),
        ({"offset1": -math.inf}, "offset", 1),
    ],
)
def test_non_finite_dh_value_names_field_and_link(override: dict[str, float], field: str, link: int) -> None:
    with pytest.raises(ValueError) as info:
        coopctl.Arm(dh=paper_dh(**override), links=paper_links())
    assert error_text(info.value).startswith(f"DH: {field}: must be finite"), error_text(info.value)


@pytest.mark.parametrize("count", [0, 4, 6])
def test_link_count_mismatch(count: int) -> None:
    links = (paper_links() * 2)[:count]
    with pytest.raises(ValueError, match=rf"links: {count} links given for 5 joints"):
        coopctl.Arm(dh=paper_dh(), links=links)


def test_an_arm_needs_a_joint() -> None:
    with pytest.raises(ValueError, match="joints"):
        coopctl.Arm(dh=[], links=[])


@pytest.mark.parametrize(
    "bad, link",
    [
        ((1.0, -1.0), 2),
        ((0.5, 0.5), 4),
        ((-math.inf, 1.0), 1),
        ((0.0, math.nan), 5),
    ],
)
def test_bad_limits_name_the_joint(bad: tuple[float, float], link: int) -> None:
    limits = [(-1.0, 1.0)] * 5
    limits[link - 1] = bad
    with pytest.raises(ValueError) as info:
        coopctl.Arm(dh=paper_dh(), links=paper_links(), limits=limits)
    assert f"limits of link {link}" in error_text(info.value)


def test_limit_count_mismatch() -> None:
    with pytest.raises(ValueError, match="limits: 3 limits given for 5 joints"):
        coopctl.Arm(dh=paper_dh(), links=paper_links(), limits=[(-1.0, 1.0)] * 3)


def homogeneous(rot: np.ndarray, pos: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = pos
    return t


BAD_BASES = {
    "scaled": homogeneous(np.diag([2.0, 1.0, 1.0])),
    "reflection": homogeneous(np.diag([1.0, 1.0, -1.0])),
    "sheared": homogeneous(np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])),
    "bottom row": np.array([[1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]),
    "nan": homogeneous(np.eye(3), (0.0, math.nan, 0.0)),
    "3x3": np.eye(3),
}


@pytest.mark.parametrize("kind", sorted(BAD_BASES))
def test_bad_base_is_a_value_error_naming_base(kind: str) -> None:
    base = BAD_BASES[kind]
    with pytest.raises(ValueError, match=r"^base"):
        coopctl.Arm(dh=paper_dh(), links=paper_links(), base=base)
    with pytest.raises(ValueError, match=r"^base"):
        coopctl.Arm.paper().with_base(base)


# ---------------------------------------------------------------- exception tree


DOMAIN_ERRORS = [
    "UnreachableError",
    "OrientationError",
    "JointLimitError",
    "ConvergenceError",
    "SingularityError",
    "InfeasibleError",
    "UnsupportedError",
    "DivergenceError",
]


@pytest.mark.parametrize("name", DOMAIN_ERRORS)
def test_domain_errors_derive_from_coopctl_error(name: str) -> None:
    cls = getattr(coopctl, name)
    assert issubclass(cls, coopctl.CoopctlError)
    assert cls is not coopctl.CoopctlError
    # Argument errors stay ValueError: catching CoopctlError must not swallow them.
    assert not issubclass(cls, ValueError)
    assert getattr(coopctl._core, name) is cls


def test_coopctl_error_is_an_exception_not_a_value_error() -> None:
    assert issubclass(coopctl.CoopctlError, Exception)
    assert not issubclass(coopctl.CoopctlError, ValueError)
    assert not issubclass(ValueError, coopctl.CoopctlError)


def test_package_exports_what_it_lists() -> None:
    for name in coopctl.__all__:
        assert hasattr(coopctl, name), name


def test_import_and_fk_in_a_fresh_interpreter() -> None:
    out = subprocess.run(
        [sys.executable, "-c", "import coopctl; print(coopctl.Arm.paper().fk([0]*5))"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    rows = [line.strip(" []") for line in out.stdout.strip().splitlines()]
    matrix = np.array([[float(v) for v in row.split()] for row in rows])
    np.testing.assert_allclose(matrix[:3, 3], [0.4, 0.0, -0.023], atol=1e-6)
