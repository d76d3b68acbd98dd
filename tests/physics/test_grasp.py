"""FrictionGrasp: eq. 6-7 in the planar case, the friction cone in 3D, and the
closed-form solve of the "actual" load relation."""

import math

import numpy as np
import pytest

from dsc_framework import InputError
from dsc_framework.errors import GraspSingular, GraspUnbounded, PhysicsError
from dsc_framework.physics.grasp import FrictionGrasp

M, MU, G = 1.0, 0.35, 9.81


def eq6_7(ax: float, ay: float) -> tuple[float, float, float]:
    """The paper's eq. 6 (x'' >= 0) and eq. 7 (x'' <= 0), written out: F1, F2, Fs1y."""
    base = math.sqrt((M * ay / 2) ** 2 + (M * G / 2) ** 2) / MU
    if ax >= 0:
        return base, base + M * ax, M * ay / 2
    return base - M * ax, base, M * ay / 2


@pytest.fixture
def grasp() -> FrictionGrasp:
    return FrictionGrasp(frames=("arm1_tip", "arm2_tip"), mass=M, mu=MU)


@pytest.mark.parametrize("ax", [3.7, -3.7, 0.0, 16.0, -16.0])
@pytest.mark.parametrize("ay", [0.0, 2.5, -8.0])
def test_planar_equals_eq_6_7(grasp: FrictionGrasp, ax: float, ay: float) -> None:
    F1, F2, Fs = eq6_7(ax, ay)
    c = grasp.forces([ax, ay, 0.0])
    assert c.normal == pytest.approx([F1, F2], rel=1e-14, abs=1e-14)
    # docs/paper.md#interaction-forces: the load pushes arm 1's tip with (+F1, -Fs1y), arm 2's with (-F2, -Fs2y).
    assert c.on_tips[0, :2] == pytest.approx([F1, -Fs], rel=1e-14, abs=1e-14)
    assert c.on_tips[1, :2] == pytest.approx([-F2, -Fs], rel=1e-14, abs=1e-14)
    # The weight is carried in z, half by each contact.
    assert c.on_tips[:, 2] == pytest.approx([-M * G / 2, -M * G / 2])
    assert grasp.paper_forces([ax, ay, 0]) == pytest.approx([F1, Fs, F2, Fs], rel=1e-14, abs=1e-14)
    # One contact sits exactly on the cone's edge (eq. 6-7 with s = 1).
    assert max(c.friction_use) == pytest.approx(1.0, abs=1e-12)


def test_random_3d_accelerations_stay_in_the_cone() -> None:
    rng = np.random.default_rng(1)
    for _ in range(300):
        n = rng.normal(size=3)
        g = rng.normal(size=3) * 5
        s = rng.uniform(1.0, 2.0)
        grasp = FrictionGrasp(
            ("a", "b"), mass=rng.uniform(0.1, 5), mu=rng.uniform(0.1, 1.5), normal=n, gravity=g, safety=s
        )
        a = rng.normal(size=3) * 10
        c = grasp.forces(a)
        # Newton: the forces the tips apply to the load sum to m (a - g).
        assert -(c.on_tips.sum(axis=0)) == pytest.approx(grasp.mass * (a - g), abs=1e-9)
        # Pushing, never pulling, and inside the cone with the margin s.
        assert np.all(c.normal >= 0)
        assert np.all(c.friction_use <= 1.0 / s + 1e-12)
        nn = grasp.normal
        for k, sign in ((0, 1.0), (1, -1.0)):
            tang = c.on_tips[k] - (c.on_tips[k] @ nn) * nn
            assert np.linalg.norm(tang) <= grasp.mu * c.normal[k] + 1e-9
            assert sign * (c.on_tips[k] @ nn) == pytest.approx(c.normal[k])


def test_solve_coupled_satisfies_the_relation() -> None:
    rng = np.random.default_rng(2)
    grasp = FrictionGrasp(("a", "b"), mass=1.0, mu=0.35, safety=1.2)
    for _ in range(200):
        # Well-conditioned maps from tip force to load acceleration (arms much heavier than m/mu).
        B = rng.normal(size=(3, 3)) * 0.05
        G1 = 0.05 * np.eye(3) + B @ B.T
        G2 = 0.05 * np.eye(3) + 0.5 * (B + B.T) * 0.1
        a0 = rng.normal(size=3) * 10
        a, c = grasp.solve_coupled(a0, G1, G2)
        assert a == pytest.approx(a0 + G1 @ c.on_tips[0] + G2 @ c.on_tips[1], abs=1e-10)
        again = grasp.forces(a)
        assert again.on_tips == pytest.approx(c.on_tips, abs=1e-10)


def test_solve_coupled_refuses_an_unbounded_squeeze() -> None:
    grasp = FrictionGrasp(("a", "b"), mass=10.0, mu=0.1)
    # Light arms whose normal push accelerates the load sideways: the squeeze
    # raises the tangential load it must hold, faster than it grows itself.
    G = 5.0 * np.outer([0.0, 1.0, 0.0], [1.0, 0.0, 0.0])
    with pytest.raises(GraspUnbounded, match="no bounded squeeze force") as err:
        grasp.solve_coupled(np.array([0.0, 1.0, 0.0]), G, -G)
    assert isinstance(err.value, PhysicsError) and not isinstance(err.value, InputError)
    assert err.value.loop_gain >= 1.0 and (err.value.mu, err.value.safety) == (0.1, 1.0)


def test_solve_coupled_reports_a_singular_relation() -> None:
    grasp = FrictionGrasp(("a", "b"), mass=1.0, mu=0.35)
    # Tip 2's normal push moves the load back by exactly what it asks for: I - G L is singular.
    G2 = -np.outer(grasp.normal, grasp.normal) / grasp.mass
    with pytest.raises(GraspSingular, match="singular"):
        grasp.solve_coupled(np.zeros(3), np.zeros((3, 3)), G2)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"mu": 0.0}, "mu must be"),
        ({"mu": float("nan")}, "mu must be"),
        ({"mass": -1.0}, "mass must be"),
        ({"safety": 0.0}, "safety factor must be a finite number > 0"),
        ({"safety": float("inf")}, "safety factor must be a finite number > 0"),
        ({"frames": ("a", "a")}, "two different tool frames"),
        ({"normal": [0, 0, 0]}, "non-zero"),
        ({"size": (0.25, -1, 0.1)}, "load size"),
    ],
)
def test_bad_grasp_settings(kwargs: dict, match: str) -> None:
    base = {"frames": ("a", "b"), "mass": 1.0, "mu": 0.35}
    with pytest.raises(InputError, match=match):
        FrictionGrasp(**{**base, **kwargs})


def test_bad_acceleration(grasp: FrictionGrasp) -> None:
    with pytest.raises(InputError, match="load acceleration"):
        grasp.forces([1.0, float("nan"), 0.0])


def test_matches_the_appendix_interaction_forces(grasp: FrictionGrasp) -> None:
    from dsc_framework.verify import appendix

    rng = np.random.default_rng(5)
    for _ in range(100):
        a = rng.normal(size=2) * 10
        assert grasp.paper_forces([a[0], a[1], 0.0]) == pytest.approx(appendix.interaction_forces(a), rel=1e-13)


def test_a_smaller_true_mu_than_planned_slips() -> None:
    from dsc_framework.physics.perturb import perturb_load

    nominal = FrictionGrasp(("a", "b"), mass=1.0, mu=0.35)
    low = perturb_load(nominal, mu_factor=0.8)  # the true mu is 20 % below the planned one
    assert low.mu == pytest.approx(0.28) and low.squeeze_mu == pytest.approx(0.35)
    a = np.array([1.0, 2.0, 0.0])
    assert low.forces(a).normal == pytest.approx(nominal.forces(a).normal)  # the same squeeze
    assert max(low.forces(a).friction_use) == pytest.approx(1 / 0.8)  # beyond the cone: slip
    assert max(perturb_load(nominal, mu_factor=1.25).forces(a).friction_use) == pytest.approx(0.8)


def test_forces_table_is_forces_row_by_row() -> None:
    """The vectorised tabulation equals the single-acceleration law (eq. 3-7) on
    both branches of sign(f_n), at f_n = 0, and for a squeeze planned with another mu."""
    rng = np.random.default_rng(3)
    A = np.vstack([rng.normal(0, 5, (40, 3)), [[0.0, 0.0, 0.0], [0.0, 0.0, 9.81], [2.0, 0.0, 9.81]]])
    for grasp in (
        FrictionGrasp(("a", "b"), mass=1.0, mu=0.35),
        FrictionGrasp(("a", "b"), mass=2.5, mu=0.2, normal=(0.0, 1.0, 1.0), safety=1.3, squeeze_mu=0.4),
    ):
        tab = grasp.forces_table(A)
        for i, a in enumerate(A):
            one = grasp.forces(a)
            for field_tab, field_one in zip(tab, one, strict=True):
                np.testing.assert_allclose(field_tab[i], field_one, rtol=1e-13, atol=1e-13)


def test_a_safety_factor_below_one_warns() -> None:
    from dsc_framework.errors import GraspWarning

    with pytest.warns(GraspWarning, match="below what the friction cone needs"):
        g = FrictionGrasp(frames=("a", "b"), mass=1.0, mu=0.35, safety=0.5)
    assert g.safety == 0.5
