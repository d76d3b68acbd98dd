"""The contact plant: a free-floating box held by two frictional contacts.

The arms hold the box in the paper's grasp configuration (the reference's
configuration at the grasp start) with a joint PD plus a squeeze feed-forward
``J_1^T (-N n) + J_2^T (N n)``; Coulomb's law then says the box sticks for a
squeeze s >= 1 times the minimum ``N = s m g / (2 mu)`` and slides down with
acceleration ``g (1 - s)`` for s < 1 (docs/paper.md, "the load as a body").
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from dsc_framework.config import Scenario, prepare
from dsc_framework.errors import InputError, PhysicsError
from dsc_framework.model.robot import RobotModel
from dsc_framework.physics.contact import ContactPlant, load_axes
from dsc_framework.physics.impulses import SolveStats

PERIOD = 1e-3  # the paper's control period (1 kHz)
KP, KD = 2000.0, 100.0  # the holding PD's gains [N m/rad, N m s/rad] (our choice)


@pytest.fixture(scope="module")
def paper():
    """The paper's scenario: its robot, grasp and the configuration at the grasp start."""
    prep = prepare(Scenario())
    start = int(np.argmax(prep.reference.grasp))
    return prep.model, prep.grasp, prep.reference.q[start].copy()


def hold_torque(robot: RobotModel, grasp, q_hold, q, v, squeeze: float) -> np.ndarray:
    """Joint PD about ``q_hold`` plus the torque that squeezes the box with ``squeeze`` [N] per tip."""
    n = grasp.normal
    J1 = robot.frame_jacobian(q, grasp.frames[0])[:3]
    J2 = robot.frame_jacobian(q, grasp.frames[1])[:3]
    return KP * (q_hold - q) - KD * v + J1.T @ (-squeeze * n) + J2.T @ (squeeze * n)


def tips_in_box(plant: ContactPlant, robot: RobotModel, rec) -> np.ndarray:
    """The two tips' positions in the box's frame [m], shape (2, 3)."""
    R = pin.Quaternion(rec.quaternion[3], *rec.quaternion[:3]).matrix()
    q = plant.q_robot
    return np.array([R.T @ (robot.frame_position(q, f) - rec.position) for f in plant.frames])


def run_hold(robot, grasp, q_hold, s: float, duration: float, **kw):
    """Hold the box with s times the minimal squeeze; the records until the box is lost or the end."""
    plant = ContactPlant(robot, grasp, step=kw.pop("step", PERIOD), grasp_start=0.0, grasp_q=q_hold, **kw)
    plant.reset(q_hold, np.zeros(robot.nv))
    squeeze = s * grasp.mass * 9.81 / (2.0 * grasp.mu)
    records, tips = [], []
    for k in range(round(duration / PERIOD)):
        u = hold_torque(robot, grasp, q_hold, plant.q_robot, plant.v_robot, squeeze)
        rec = plant.advance(k * PERIOD, PERIOD, u)
        if "lost" in rec.states:
            break
        records.append(rec)
        tips.append(tips_in_box(plant, robot, rec))
    return plant, records, np.array(tips)


@pytest.mark.parametrize("mu", [0.35, 0.8])
def test_twice_the_squeeze_holds_the_box(paper, mu):
    robot, grasp, q_hold = paper
    grasp = dataclasses.replace(grasp, mu=mu)
    plant, records, tips = run_hold(robot, grasp, q_hold, 2.0, 2.0)
    assert len(records) == 2000  # never lost
    assert all(r.states == ("stick", "stick") for r in records[10:])
    drift = np.linalg.norm(tips - tips[0], axis=2).max()
    assert drift < 1e-6  # the box moves less than 1 um against the tips (measured: 0.01 um, 0.1 um)
    last = records[-1]
    # Each contact carries half the weight (eq. 3) with the commanded squeeze as its normal force.
    np.testing.assert_allclose(last.tangential_norm, 0.5 * grasp.mass * 9.81, rtol=0.02)
    np.testing.assert_allclose(last.normal, 2.0 * grasp.mass * 9.81 / (2.0 * mu), rtol=0.02)
    np.testing.assert_allclose(last.friction_use, 0.5, rtol=0.03)
    assert last.violation < 1e-6 and sum(r.unconverged for r in records) == 0


@pytest.mark.parametrize(("mu", "s"), [(0.35, 0.5), (0.8, 0.5), (0.35, 0.8)])
def test_too_little_squeeze_slides_with_coulombs_acceleration(paper, mu, s):
    """The box let go at the start (``release_window = 0``: only the tips hold
    it) slides down at g (1 - s). Measured: within 3e-8 (mu 0.35, s 0.5), 1.3e-6
    (mu 0.8) and 1.2e-7 (s 0.8) of it; the bound, 1e-5, is 8 times the worst."""
    robot, grasp, q_hold = paper
    grasp = dataclasses.replace(grasp, mu=mu)
    plant, records, tips = run_hold(robot, grasp, q_hold, s, 1.0, release_window=0.0)
    assert len(records) < 1000  # the box slid off the tips
    assert slide_acceleration(records) == pytest.approx(-9.81 * (1.0 - s), rel=1e-5)
    assert all(r.states == ("slip", "slip") for r in records[5:])
    assert sum(r.unconverged for r in records) == 0
    # Sliding friction sits on the cone's edge (Coulomb: |f_t| = mu f_n).
    np.testing.assert_allclose(records[-1].friction_use, 1.0, rtol=1e-3)
    # The box left the tips when a tip passed its face's upper edge.
    assert tips[-1][:, 2].max() == pytest.approx(0.5 * grasp.size[2], abs=0.002)


def slide_acceleration(records) -> float:
    """The box's vertical acceleration [m/s^2]: a parabola fitted to its height after 10 ms."""
    t = np.array([r.time for r in records])
    z = np.array([r.position[2] for r in records])
    keep = t > 0.01  # after the first steps of closing the contacts
    return 2.0 * float(np.polyfit(t[keep], z[keep], 2)[0])


def test_pgs_gives_the_same_slide(paper):
    """PGS first (ADMM only where PGS reaches its iteration limit, as on the
    step where the contacts close) gives Coulomb's slide too, less exactly:
    PGS stops at its own residuals below the tolerance with the box sliding
    0.10 % slower than g (1 - s) (measured over these 0.1 s; ADMM: 1.5e-8);
    the bound is twice that."""
    robot, grasp, q_hold = paper
    _, admm, _ = run_hold(robot, grasp, q_hold, 0.5, 0.1, release_window=0.0)
    _, pgs, _ = run_hold(robot, grasp, q_hold, 0.5, 0.1, solver="pgs", release_window=0.0)
    assert slide_acceleration(admm) == pytest.approx(-0.5 * 9.81, rel=1e-5)
    assert slide_acceleration(pgs) == pytest.approx(-0.5 * 9.81, rel=2e-3)
    assert sum(r.unconverged for r in admm) == 0
    assert sum(r.unconverged for r in pgs) == 0


@pytest.mark.parametrize("mu", [0.35, 1e-6])
def test_energy_does_not_grow_without_damping_and_torque(paper, mu):
    """No gravity (so the box stays between the tips), no damping, zero torque:
    the tips hit the box and move on; the energy may only fall."""
    _, grasp, q_hold = paper
    model = pin.Model(paper[0].model)
    model.damping[:] = 0.0
    model.gravity.linear = np.zeros(3)
    robot = RobotModel(model)
    plant = ContactPlant(robot, dataclasses.replace(grasp, mu=mu), step=PERIOD, grasp_start=0.0, grasp_q=q_hold)
    J = np.vstack([robot.frame_jacobian(q_hold, f)[:2] for f in grasp.frames])
    v0 = np.linalg.solve(J, [-0.2, 0.1, 0.2, 0.1])  # each tip into its face, both along +y [m/s]
    plant.reset(q_hold, v0)
    energy = [plant.energy()]
    states = set()
    for k in range(1000):
        rec = plant.advance(k * PERIOD, PERIOD, np.zeros(robot.nv))
        energy.append(plant.energy())
        states.update(rec.states)
    rise = np.diff(energy).max()
    # Measured: the energy falls at every step (by at least 2.6e-10 J); the margin allows 9e-9 J.
    assert rise < 1e-7 * energy[0]
    assert energy[-1] < energy[0]  # the impact is plastic
    assert "stick" in states or "slip" in states  # the contacts did act


def roll_after(paper, radius: float) -> tuple[float, float]:
    """The box held with twice the squeeze and started rolling at 1 rad/s about
    the line through the contacts: its roll [deg] and roll rate [rad/s] after 2 s."""
    robot, grasp, q_hold = paper
    plant = ContactPlant(robot, grasp, step=PERIOD, grasp_start=0.0, grasp_q=q_hold, patch_radius=radius)
    plant.reset(q_hold, np.zeros(robot.nv), load_twist=[0, 0, 0, *grasp.normal])
    squeeze = 2.0 * grasp.mass * 9.81 / (2.0 * grasp.mu)
    for k in range(2000):
        u = hold_torque(robot, grasp, q_hold, plant.q_robot, plant.v_robot, squeeze)
        rec = plant.advance(k * PERIOD, PERIOD, u)
    assert rec.states[0] != "lost" and rec.states[1] != "lost"
    R0 = load_axes(grasp.normal, robot.gravity)
    R = pin.Quaternion(rec.quaternion[3], *rec.quaternion[:3]).matrix()
    roll = float(np.degrees(pin.log3(R0.T @ R) @ np.array([1.0, 0.0, 0.0])))
    return roll, float(rec.twist[3:] @ grasp.normal)


def test_point_contacts_let_a_held_box_roll(paper):
    roll, rate = roll_after(paper, 0.0)
    assert roll > 100.0  # no torsional friction: it keeps its 1 rad/s (114.6 deg in 2 s)
    assert rate == pytest.approx(1.0, rel=0.01)


def test_a_contact_patch_stops_the_roll(paper):
    roll, rate = roll_after(paper, 0.003)
    assert abs(roll) < 3.0
    assert abs(rate) < 1e-3


def test_the_support_carries_the_weight_until_the_grasp_starts(paper):
    """The arms held at the faces without a squeeze: the box rests on its
    support, which carries its weight (m g to the solver's tolerance; measured
    9.8087-9.8104 N) and lets it sink or move by nothing that counts (measured:
    76 nm in 0.1 s, the tips' PD settling against it); the squeeze after the
    grasp start takes it (both contacts closed with twice the friction the
    weight needs): the support lets go after the first period."""
    robot, grasp, q_hold = paper
    plant = ContactPlant(robot, grasp, step=PERIOD, grasp_start=0.1, grasp_q=q_hold)
    plant.reset(q_hold, np.zeros(robot.nv))
    start = plant.q[robot.nq :].copy()
    weight = grasp.mass * 9.81
    assert plant.resting_force() == pytest.approx(weight, rel=1e-12)
    for k in range(100):
        rec = plant.advance(k * PERIOD, PERIOD, hold_torque(robot, grasp, q_hold, plant.q_robot, plant.v_robot, 0.0))
        assert rec.supported and rec.normal.max() < 1e-3  # the tips touch it, but do not press
        assert rec.support_force == pytest.approx(weight, rel=1e-3)
    assert np.abs(plant.q[robot.nq :] - start).max() < 3e-7
    squeeze = 2.0 * weight / (2.0 * grasp.mu)
    rec = plant.advance(0.1, PERIOD, hold_torque(robot, grasp, q_hold, plant.q_robot, plant.v_robot, squeeze))
    assert not rec.supported and "open" not in rec.states


def test_a_push_slides_the_box_on_its_support(paper):
    """Before the grasp (the support never lets go here) one tip pushes the box
    along the grasp normal with 5 N, the other arm free: the box is no weld:
    it moves with the tips along -e1 (3.3 mm in 0.1 s, measured) on its
    support, which still carries its weight and keeps its height, and the push
    stays a push (the normal force below the 5 N commanded; measured <= 2.7 N)
    instead of climbing against a box that cannot move. (How the weight is
    shared between the support and the tips' friction while both hold it is
    not fixed by rigid contact; the solver's split gives the support 8.8-9.9 N.)"""
    robot, grasp, q_hold = paper
    plant = ContactPlant(robot, grasp, step=PERIOD, grasp_start=np.inf, grasp_q=q_hold)
    plant.reset(q_hold, np.zeros(robot.nv))
    p0 = plant.q[robot.nq : robot.nq + 3].copy()
    records = []
    for k in range(100):
        J1 = robot.frame_jacobian(plant.q_robot, grasp.frames[0])[:3]
        u = J1.T @ (-5.0 * grasp.normal)
        u[2:] = 0.0  # arm 2 unactuated
        records.append(plant.advance(k * PERIOD, PERIOD, u))
    moved = plant.q[robot.nq : robot.nq + 3] - p0
    assert moved @ grasp.normal < -2e-3 and abs(moved[2]) < 1e-8
    assert all(r.supported for r in records)
    assert max(r.normal.max() for r in records) < 5.0
    assert min(r.support_force for r in records) > 0.8 * grasp.mass * 9.81


def test_an_empty_grasp_falls_after_the_release_window(paper):
    """Nobody squeezes: the tips never carry the weight, so the support lets go
    at the window's end and the box falls."""
    robot, grasp, q_hold = paper
    plant = ContactPlant(robot, grasp, step=PERIOD, grasp_start=0.0, grasp_q=q_hold, release_window=0.02)
    plant.reset(q_hold, np.zeros(robot.nv))
    u = np.zeros(robot.nv)
    records = [plant.advance(k * PERIOD, PERIOD, u) for k in range(60)]
    assert records[18].supported and not records[19].supported  # the period that ends at 20 ms
    assert records[18].position[2] == pytest.approx(0.0, abs=1e-8) and records[18].support_force > 9.7
    assert records[-1].position[2] < -1e-3  # no squeeze: it falls
    assert records[-1].support_force == 0.0


def test_a_squeeze_too_weak_for_the_weight_is_let_go_at_the_window_end(paper):
    """Half the squeeze the weight needs: the tips' cones cannot carry it, so
    the support holds it until the window ends, and then it slides."""
    robot, grasp, q_hold = paper
    _, records, _ = run_hold(robot, grasp, q_hold, 0.5, 0.1, release_window=0.03)
    supported = [r.supported for r in records]
    assert supported.index(False) == 29  # released in the period that ends at 30 ms
    assert abs(records[28].position[2]) < 1e-7 and records[-1].position[2] < -1e-3


def test_the_support_lets_go_of_a_box_that_leaves_it(paper):
    """Without gravity the support carries nothing: the box is off it, so it
    lets go after the first step from the grasp start (a lifted box, the same rule)."""
    _, grasp, q_hold = paper
    model = pin.Model(paper[0].model)
    model.gravity.linear = np.zeros(3)
    robot = RobotModel(model)
    plant = ContactPlant(robot, grasp, step=PERIOD, grasp_start=0.005, grasp_q=q_hold, release_window=1.0)
    plant.reset(q_hold, np.zeros(robot.nv))
    records = [plant.advance(k * PERIOD, PERIOD, np.zeros(robot.nv)) for k in range(8)]
    assert [r.supported for r in records] == [True] * 5 + [False] * 3
    assert all(r.support_force == 0.0 for r in records)


def test_the_support_lets_go_of_a_box_carried_off_its_footprint(paper):
    """The tips, with 0.3 of the squeeze that carries the weight, drag the box
    8 cm along e2 in 0.4 s (a half-cosine) on its practically frictionless
    support: once the box's centre is past the edge of its footprint (half its
    0.1 m extent along e2), the support lets go, and not before."""
    robot, grasp, q_hold = paper
    plant = ContactPlant(robot, grasp, step=PERIOD, grasp_start=0.0, grasp_q=q_hold, release_window=10.0)
    plant.reset(q_hold, np.zeros(robot.nv))
    e2 = load_axes(grasp.normal, robot.gravity)[:, 1]
    squeeze = 0.3 * grasp.mass * 9.81 / (2.0 * grasp.mu)
    q_ref, T, D = q_hold.copy(), 0.4, 0.08
    records = []
    for k in range(round(T / PERIOD)):
        speed = 0.5 * D * np.pi / T * np.sin(np.pi * (k + 1) * PERIOD / T)
        J = np.vstack([robot.frame_jacobian(q_ref, f)[:3] for f in grasp.frames])
        qd_ref = np.linalg.lstsq(J, np.concatenate([speed * e2, speed * e2]), rcond=None)[0]
        q_ref = q_ref + PERIOD * qd_ref
        u = hold_torque(robot, grasp, q_ref, plant.q_robot, plant.v_robot, squeeze) + KD * qd_ref
        records.append(plant.advance(k * PERIOD, PERIOD, u))
        if not records[-1].supported:
            break
    assert not records[-1].supported
    offsets = [(r.position - records[0].position) @ e2 for r in records]
    assert offsets[-1] > 0.05 and offsets[-2] < 0.05 + 1e-3  # let go at the footprint's edge
    assert all(r.support_force > 0.0 for r in records[:-1])  # it carried the box until then


def test_the_disturbance_enters_like_a_negative_torque(paper):
    robot, grasp, q_hold = paper
    runs = []
    for u, w in ((np.array([1.0, -2.0, 0.5, 3.0]), None), (np.zeros(4), lambda t: -np.array([1.0, -2.0, 0.5, 3.0]))):
        plant = ContactPlant(robot, grasp, step=1e-4, grasp_start=10.0, grasp_q=robot.neutral())
        plant.reset(q_hold, np.zeros(robot.nv))
        plant.advance(0.0, PERIOD, u, w)
        runs.append(plant.v_robot)
    np.testing.assert_allclose(runs[0], runs[1], rtol=1e-12)
    assert np.abs(runs[0]).max() > 0


def test_free_motion_is_eq_8(paper):
    """Without contact, one step is v+ = v + h q'' with q'' from eq. 8 (ABA, B v, the disturbance)."""
    robot, grasp, q_hold = paper
    plant = ContactPlant(robot, grasp, step=1e-4, grasp_start=np.inf, grasp_q=robot.neutral())
    q0, v0 = q_hold + 0.1, np.array([0.3, -0.2, 0.5, 0.1])
    u, w = np.array([5.0, -3.0, 2.0, 1.0]), np.array([0.5, 0.2, -0.1, 0.3])
    plant.reset(q0, v0)
    rec = plant.advance(0.0, 1e-4, u, lambda t: w)
    v1 = v0 + 1e-4 * robot.forward_dynamics(q0, v0, u - w)
    np.testing.assert_allclose(plant.v_robot, v1, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(plant.q_robot, q0 + 1e-4 * v1, rtol=0, atol=1e-14)
    assert rec.states == ("lost", "lost") and rec.supported


def test_persistent_non_convergence_is_a_physics_error(paper):
    """One iteration (of each solver) is too few to close the contacts: every
    step fails, recorded in the records until the third in a row raises."""
    robot, grasp, q_hold = paper
    squeeze = 2.0 * grasp.mass * 9.81 / (2.0 * grasp.mu)
    plant = ContactPlant(
        robot, grasp, step=PERIOD, grasp_start=0.0, grasp_q=q_hold, max_iterations=1, max_unconverged=3
    )
    plant.reset(q_hold, np.zeros(robot.nv))
    records = []
    with pytest.raises(PhysicsError) as err:
        for k in range(5):
            u = hold_torque(robot, grasp, q_hold, plant.q_robot, plant.v_robot, squeeze)
            records.append(plant.advance(k * PERIOD, PERIOD, u))
    assert [r.unconverged for r in records] == [1, 1] and records[0].residual > 1e-4
    assert err.value.time == pytest.approx(2 * PERIOD)
    assert "did not converge for 3 steps" in str(err.value) and "residual" in str(err.value)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"mu": 0.0}, "mu"),
        ({"mu": -1.0}, "mu"),
        ({"mass": float("nan")}, "mass"),
        ({"size": (0.25, 0.0, 0.1)}, "size"),
        ({"size": (0.25, 0.1)}, "size"),
        ({"step": 0.0}, "step"),
        ({"baumgarte": 1.5}, "baumgarte"),
        ({"correction_speed": 0.0}, "correction_speed"),
        ({"solver": "lcp"}, "solver"),
        ({"tolerance": -1e-6}, "tolerance"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"patch_radius": -0.001}, "patch_radius"),
        ({"patch_points": 2}, "patch_points"),
        ({"grasp_start": float("nan")}, "grasp_start"),
    ],
)
def test_bad_settings_are_one_line_input_errors(paper, kwargs, key):
    robot, grasp, q_hold = paper
    args = {"step": PERIOD, "grasp_start": 0.0, **kwargs}
    with pytest.raises(InputError) as err:
        ContactPlant(robot, grasp, grasp_q=q_hold, **args)
    assert err.value.key == key
    assert "\n" not in str(err.value) and repr(kwargs[key]) in str(err.value)
    assert err.value.valid


def test_a_step_that_does_not_divide_the_period_is_refused(paper):
    robot, grasp, q_hold = paper
    plant = ContactPlant(robot, grasp, step=3e-4, grasp_start=0.0, grasp_q=q_hold)
    plant.reset(q_hold, np.zeros(robot.nv))
    with pytest.raises(InputError) as err:
        plant.advance(0.0, PERIOD, np.zeros(robot.nv))
    assert err.value.key == "step" and err.value.value == 3e-4
    assert "0.0003" in str(err.value) and "0.001" in str(err.value)


def test_a_wrong_torque_size_is_refused(paper):
    robot, grasp, q_hold = paper
    plant = ContactPlant(robot, grasp, step=PERIOD, grasp_start=0.0, grasp_q=q_hold)
    plant.reset(q_hold, np.zeros(robot.nv))
    with pytest.raises(InputError):
        plant.advance(0.0, PERIOD, np.zeros(3))
    with pytest.raises(InputError) as err:
        plant.reset(q_hold, np.zeros(robot.nv), load_twist=[0, 0, 1])
    assert err.value.key == "load_twist"


@pytest.mark.parametrize("speed", [0.01, 1e3])
def test_a_tip_inside_its_face_is_pushed_out_gently(paper, speed):
    """Tips that start 0.3 mm inside their faces (a box 0.6 mm wider than the
    tips' distance): the correction, bounded at 0.01 m/s, pushes them out while
    the squeeze holds the box; unbounded (0.2 of 0.3 mm per 0.1 ms step: 0.6 m/s)
    it kicks the arms off the box: both contacts are open after the first period."""
    robot, grasp, q_hold = paper
    wide = dataclasses.replace(grasp, size=(0.2506, *grasp.size[1:]))
    plant, records, _ = run_hold(robot, wide, q_hold, 2.0, 0.2, step=1e-4, correction_speed=speed)
    if speed < 1.0:
        # out by 10 um per 1 ms period (measured: 291 um left after the first)
        assert records[0].violation == pytest.approx(2.9e-4, rel=0.02)
        assert len(records) == 200 and all(set(r.states) <= {"stick", "slip"} for r in records)  # never open
        assert records[-1].states == ("stick", "stick") and records[-1].violation < 1e-5
    else:
        assert records[0].states == ("open", "open") and records[0].violation == 0.0


def test_stick_steps_while_held(paper) -> None:
    """Twice the squeeze, 0.2 ms steps and 1 ms stick steps: after the support
    lets go each period is one stick step (none retaken), and the box stays in
    stick within 1 um of the tips (as at 1 ms steps above)."""
    robot, grasp, q_hold = paper
    plant = ContactPlant(robot, grasp, step=2e-4, stick_step=PERIOD, grasp_start=0.0, grasp_q=q_hold)
    assert plant.stick_steps == 5 and plant.stick_step == pytest.approx(PERIOD)
    plant.reset(q_hold, np.zeros(robot.nv))
    squeeze = 2.0 * grasp.mass * 9.81 / (2.0 * grasp.mu)
    recs, tips = [], []
    for k in range(300):
        u = hold_torque(robot, grasp, q_hold, plant.q_robot, plant.v_robot, squeeze)
        recs.append(plant.advance(k * PERIOD, PERIOD, u))
        tips.append(tips_in_box(plant, robot, recs[-1]))
    assert recs[0].steps == 5 and not recs[0].supported  # let go at the end of the first period
    assert all(r.steps == 1 and r.retaken == 0 and r.states == ("stick", "stick") for r in recs[1:])
    assert np.abs(np.array(tips) - tips[1]).max() < 1e-6


def test_a_slip_within_a_stick_step_is_retaken_at_the_step(paper) -> None:
    """The box held with stick steps, then the squeeze cut to half of the
    minimum: the period's stick step ends with the contacts sliding, so it is
    undone and the period is stepped at 0.2 ms from the state before it; the
    period is the one the same plant takes without stick steps from that state
    (to the solver's tolerance), and the box slides from its first step."""
    robot, grasp, q_hold = paper
    plant = ContactPlant(robot, grasp, step=2e-4, stick_step=PERIOD, grasp_start=0.0, grasp_q=q_hold)
    plant.reset(q_hold, np.zeros(robot.nv))
    minimum = grasp.mass * 9.81 / (2.0 * grasp.mu)
    for k in range(50):
        u = hold_torque(robot, grasp, q_hold, plant.q_robot, plant.v_robot, 2.0 * minimum)
        rec = plant.advance(k * PERIOD, PERIOD, u)
    assert rec.states == ("stick", "stick") and rec.steps == 1
    u = hold_torque(robot, grasp, q_hold, plant.q_robot, plant.v_robot, 0.5 * minimum)
    plant_stats = SolveStats()
    saved = plant._save(plant_stats)
    slid = plant.advance(50 * PERIOD, PERIOD, u)
    assert slid.retaken == 1 and slid.steps == 1 + 5  # the stick step, then its five steps
    assert slid.states == ("slip", "slip")
    after = plant.q.copy(), plant.v.copy()
    plant._restore(saved, plant_stats)
    plant.set_stick_step(None)
    short = plant.advance(50 * PERIOD, PERIOD, u)
    assert short.steps == 5 and short.retaken == 0 and short.states == slid.states
    np.testing.assert_allclose(after[0], plant.q, rtol=0, atol=1e-7 * PERIOD)
    np.testing.assert_allclose(after[1], plant.v, rtol=0, atol=1e-7)
    np.testing.assert_allclose(slid.normal, short.normal, rtol=0, atol=1e-5)
    # Taken as a stick step and kept, the period would have moved the box otherwise.
    plant._restore(saved, plant_stats)
    plant.set_stick_step(PERIOD)
    kept = plant._substep(50 * PERIOD, u, plant_stats, PERIOD)
    assert not plant._sticking and kept[3] != [False, False]
    assert np.abs(plant.q - after[0]).max() > 1e-7


@pytest.mark.parametrize("stick_step", [3e-4, 1e-4, 0.0, -1e-3, float("nan"), "fast"])
def test_a_bad_stick_step_is_refused(paper, stick_step) -> None:
    robot, grasp, q_hold = paper
    with pytest.raises(InputError, match="stick_step") as err:
        ContactPlant(robot, grasp, step=2e-4, stick_step=stick_step, grasp_start=0.0, grasp_q=q_hold)
    assert err.value.key == "stick_step"
    assert err.value.value == stick_step or stick_step != stick_step  # NaN != NaN
