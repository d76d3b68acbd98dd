"""The native contact plant against the Python one: the twin tests of the contact plant.

``NativeContactPlant`` (``simulation/native/contact.hpp``) is the C++ twin of
:class:`~dsc_framework.physics.contact.ContactPlant`. Here both step the same
periods from the same states, in the situations the plant meets: the box on
its support, held, sliding off, dropped, set spinning, on a robot with
nq != nv, and a solve that fails; then whole runs through the loop on both
engines. Every output is compared: the box's pose and twist, each contact's
normal and friction force, friction use, slip speed and state, the
violation, the support's force and hold, and the solver's statistics.

The tolerances are tied to the solver's, TOL = 1e-7 (absolute and relative,
on the contact problem's feasibility and complementarity): velocities to TOL
[m/s], positions to TOL over a period (1e-10 m), forces to 10 TOL of the
largest force of the period, friction use to 10 TOL, the residual to TOL.
Where the problem has one solution the twins run the same iterations on the
same numbers and agree far better (measured: forces within 1e-7 of the
largest, velocities within 5e-9 m/s, equal iteration counts on every period);
the bounds leave room for a step whose iteration count differs by one, which
moves the impulses by up to the tolerance. While the support and the tips'
friction both hold the box the problem has many solutions (how they share the
weight is not fixed by rigid contact); there only what is fixed is compared.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pinocchio as pin
import pytest

from dsc_framework.config import Scenario, prepare
from dsc_framework.control import make_controller
from dsc_framework.errors import LoadEventWarning, PhysicsError
from dsc_framework.model.robot import RobotModel
from dsc_framework.physics.contact import STATES, ContactPlant
from dsc_framework.physics.impulses import unconverged_error
from dsc_framework.results import metrics as mt
from dsc_framework.simulation.loop import simulate
from dsc_framework.simulation.python_plant import Plant

PERIOD = 1e-3
KP, KD = 2000.0, 100.0  # a holding joint PD (our choice, as in tests/physics/test_contact.py)
TOL = 1e-7  # the solver's tolerance (ContactPlant's default)


@pytest.fixture(scope="module")
def paper():
    prep = prepare(Scenario())
    start = int(np.argmax(prep.reference.grasp))
    return prep.model, prep.grasp, prep.reference.q[start].copy(), prep.urdf_text


def continuous_paper(urdf_text: str, gravity) -> RobotModel:
    """The paper's robot with the first joint of each arm continuous (nq = nv + 2)."""
    for name in ("arm1_joint1", "arm2_joint1"):
        urdf_text = urdf_text.replace(
            f'<joint name="{name}" type="revolute">', f'<joint name="{name}" type="continuous">'
        )
    robot = RobotModel.from_urdf(urdf_text, gravity=gravity)
    assert robot.nq == robot.nv + 2
    return robot


def squeeze_torque(robot, grasp, q_hold, q, v, s: float) -> np.ndarray:
    """A joint PD about ``q_hold`` plus the torque that squeezes the box with s times the minimum."""
    n, N = grasp.normal, s * grasp.mass * 9.81 / (2.0 * grasp.mu)
    J1 = robot.frame_jacobian(q, grasp.frames[0])[:3]
    J2 = robot.frame_jacobian(q, grasp.frames[1])[:3]
    dq = pin.difference(robot.model, q, q_hold)
    return KP * dq - KD * v + J1.T @ (-N * n) + J2.T @ (N * n)


def assert_records_agree(py, nat: dict, position: float = TOL * PERIOD) -> None:
    """A Python ContactRecord and the native period's numbers agree, every field
    (the tolerances of the module's docstring; ``position`` [m] the positions')."""
    force = 10 * TOL * max(1.0, float(np.abs(py.normal).max()), abs(py.support_force))
    np.testing.assert_allclose(nat["position"], py.position, rtol=0, atol=position)
    np.testing.assert_allclose(nat["quaternion"], py.quaternion, rtol=0, atol=position)
    np.testing.assert_allclose(nat["twist"], py.twist, rtol=0, atol=TOL)
    np.testing.assert_allclose(nat["normal"], py.normal, rtol=0, atol=force)
    tangential = np.reshape(nat["tangential"], (2, 3))
    np.testing.assert_allclose(tangential, py.tangential, rtol=0, atol=force)
    np.testing.assert_allclose(np.linalg.norm(tangential, axis=1), py.tangential_norm, rtol=0, atol=force)
    np.testing.assert_allclose(nat["friction_use"], py.friction_use, rtol=0, atol=10 * TOL)
    np.testing.assert_allclose(nat["slip_speed"], py.slip_speed, rtol=0, atol=TOL)
    assert tuple(STATES[i] for i in nat["states"]) == py.states
    assert nat["supported"] == py.supported
    assert nat["violation"] == pytest.approx(py.violation, abs=position)
    assert nat["support_force"] == pytest.approx(py.support_force, abs=force)
    assert nat["residual"] == pytest.approx(py.residual, abs=TOL)
    assert nat["unconverged"] == py.unconverged
    assert (nat["steps"], nat["retaken"]) == (py.steps, py.retaken)


def twin_periods(
    native_module, plant: ContactPlant, robot, torque, periods: int, W=None, t0=0.0, position: float = TOL * PERIOD
):
    """Step ``plant`` and its native twin ``periods`` periods with ``torque(q, v)``
    (the Python plant's state); compare every output after each, the whole
    state (q to ``position``, by default TOL over a period, v to TOL), and the
    solvers' iteration counts (equal on at least 95 % of the periods, as one
    step's count may differ by one). Returns the Python records."""
    native = native_module.NativeContactPlant(plant.model, plant.parameters())
    native.reset(plant.q, plant.v)
    n = plant.steps_per_period(PERIOD)
    records, iterations = [], []
    for k in range(periods):
        t = t0 + k * PERIOD
        u = torque(plant.q_robot, plant.v_robot)
        table = np.zeros((n, robot.nv)) if W is None else np.array([W(t + j * plant.step) for j in range(n)])
        py = plant.advance(t, PERIOD, u, table)
        nat = native.period(t, n, u, table)
        assert_records_agree(py, nat, position)
        np.testing.assert_allclose(native.q, plant.q, rtol=0, atol=position)
        np.testing.assert_allclose(native.v, plant.v, rtol=0, atol=TOL)
        iterations.append((py.iterations, nat["iterations"]))
        records.append(py)
        if py.states == ("lost", "lost") and not py.supported:
            break
    same = np.mean([a == b for a, b in iterations])
    assert same >= 0.95, f"the iteration counts differ on {100 * (1 - same):.1f} % of the periods"
    return records


def test_held_box_twin(native_module, paper):
    robot, grasp, q_hold, _ = paper
    plant = ContactPlant(robot, grasp, step=1e-4, grasp_start=0.0, grasp_q=q_hold)
    plant.reset(q_hold, np.zeros(robot.nv))
    recs = twin_periods(native_module, plant, robot, lambda q, v: squeeze_torque(robot, grasp, q_hold, q, v, 2.0), 150)
    assert recs[-1].states == ("stick", "stick") and not recs[-1].supported


def test_stick_steps_twin(native_module, paper):
    """0.2 ms steps and 1 ms stick steps: twice the squeeze for 60 ms (each
    period one stick step once the support let go), then half of it: the
    period's stick step ends sliding, both engines retake it at 0.2 ms, and the
    box slides off the tips."""
    robot, grasp, q_hold, _ = paper
    plant = ContactPlant(robot, grasp, step=2e-4, stick_step=PERIOD, grasp_start=0.0, grasp_q=q_hold)
    assert plant.parameters().stick_steps == 5
    plant.reset(q_hold, np.zeros(robot.nv))
    periods = iter(range(10**6))

    def torque(q, v):
        return squeeze_torque(robot, grasp, q_hold, q, v, 2.0 if next(periods) < 60 else 0.5)

    recs = twin_periods(native_module, plant, robot, torque, 400)
    assert [r.steps for r in recs[1:60]] == [1] * 59
    assert recs[60].retaken == 1 and recs[60].steps == 6 and "slip" in recs[60].states
    assert sum(r.retaken for r in recs) == 1  # then it slides: no stick step
    assert recs[-1].states == ("lost", "lost")


@pytest.mark.parametrize(("s", "step", "window"), [(2.0, 1e-4, 0.05), (0.5, PERIOD, 0.0)])
def test_pgs_first_twin(native_module, paper, s, step, window):
    """``solver = "pgs"``: PGS tried first, ADMM where it reaches its limit:
    held with twice the squeeze, and sliding off with half of it."""
    robot, grasp, q_hold, _ = paper
    plant = ContactPlant(robot, grasp, step=step, grasp_start=0.0, grasp_q=q_hold, solver="pgs", release_window=window)
    assert plant.parameters().solvers == (1, 0)
    plant.reset(q_hold, np.zeros(robot.nv))
    torque = lambda q, v: squeeze_torque(robot, grasp, q_hold, q, v, s)  # noqa: E731
    recs = twin_periods(native_module, plant, robot, torque, 150 if s > 1 else 400)
    if s > 1:  # held, though PGS's own stopping test leaves its patch points sliding (mm/s): "slip"
        assert not recs[-1].supported and set(recs[-1].states) <= {"stick", "slip"}
    else:
        assert recs[-1].states == ("lost", "lost")


def test_a_shared_weight_twin(native_module, paper):
    """Half the squeeze the weight needs, on the support for 40 ms: the support
    and the tips' friction both hold the box, and rigid contact does not fix
    how they share its weight (measured: the engines' support forces differ by
    up to 10 N, each between 5 and 15 N). What is fixed agrees: the box's pose
    (measured within 7e-8 m; the bound 1e-6 m holds through the slide after),
    the contacts' hold and the period the support lets go."""
    robot, grasp, q_hold, _ = paper
    plant = ContactPlant(robot, grasp, step=2e-4, grasp_start=0.0, grasp_q=q_hold, release_window=0.04)
    plant.reset(q_hold, np.zeros(robot.nv))
    native = native_module.NativeContactPlant(plant.model, plant.parameters())
    native.reset(plant.q, plant.v)
    n = plant.steps_per_period(PERIOD)
    for k in range(70):
        u = squeeze_torque(robot, grasp, q_hold, plant.q_robot, plant.v_robot, 0.5)
        py, nat = (
            plant.advance(k * PERIOD, PERIOD, u, np.zeros((n, 4))),
            native.period(k * PERIOD, n, u, np.zeros((n, 4))),
        )
        assert nat["supported"] == py.supported == (k < 39)  # let go in the period that ends at 40 ms
        np.testing.assert_allclose(nat["position"], py.position, rtol=0, atol=1e-6)
        assert "open" not in py.states and all(STATES[i] != "open" for i in nat["states"])


def test_sliding_box_twin(native_module, paper):
    """Half the squeeze, the box let go at the start: it slides down the faces
    (both contacts on the cone's edge) until it leaves them."""
    robot, grasp, q_hold, _ = paper
    plant = ContactPlant(robot, grasp, step=PERIOD, grasp_start=0.0, grasp_q=q_hold, release_window=0.0)
    plant.reset(q_hold, np.zeros(robot.nv))
    torque = lambda q, v: squeeze_torque(robot, grasp, q_hold, q, v, 0.5)  # noqa: E731
    recs = twin_periods(native_module, plant, robot, torque, 400)
    assert ("slip", "slip") in [r.states for r in recs]
    assert recs[-1].states == ("lost", "lost")  # it fell out within the 0.4 s


def test_support_and_disturbance_twin(native_module, paper):
    """Before the grasp start the box rests on its support while the arms move
    under a disturbance; then it falls free. Its velocity leaves the support's
    solve within TOL of the other engine's (measured: 6.8e-9 m/s, rad/s), and
    in free fall that difference adds up in its pose (measured: the quaternion
    within 1.03e-10 after 0.1 s): the positions are bounded by TOL over the
    run's 0.1 s."""
    robot, grasp, q_hold, _ = paper
    plant = ContactPlant(robot, grasp, step=2e-4, grasp_start=0.05, grasp_q=q_hold, release_window=0.02)
    plant.reset(q_hold + 0.01, np.array([0.2, -0.1, 0.3, 0.1]))
    W = lambda t: np.array([np.sin(30 * t), 2.0, -np.cos(20 * t), 0.5])  # noqa: E731
    recs = twin_periods(native_module, plant, robot, lambda q, v: np.zeros(robot.nv), 100, W=W, position=TOL * 0.1)
    assert recs[0].supported and not recs[-1].supported  # released at the end of the window
    assert recs[-1].position[2] < recs[0].position[2] - 1e-4  # nobody squeezes it: it falls


def test_spinning_box_and_continuous_joints_twin(native_module, paper):
    """A box set spinning on release, held by a robot whose first joints are continuous (nq != nv)."""
    robot, grasp, q_hold, urdf_text = paper
    robot_c = continuous_paper(urdf_text, robot.gravity)
    qc = np.concatenate(
        [[np.cos(q_hold[0]), np.sin(q_hold[0])], q_hold[1:2], [np.cos(q_hold[2]), np.sin(q_hold[2])], q_hold[3:]]
    )
    assert robot_c.nq == robot.nq + 2
    np.testing.assert_allclose(
        robot_c.frame_position(qc, grasp.frames[0]), robot.frame_position(q_hold, grasp.frames[0]), atol=1e-12
    )
    plant = ContactPlant(robot_c, grasp, step=5e-4, grasp_start=0.0, grasp_q=qc, patch_points=4)
    plant.reset(qc, np.zeros(robot_c.nv), load_twist=[0.0, 0.0, 0.0, *(0.5 * grasp.normal)])
    recs = twin_periods(native_module, plant, robot_c, lambda q, v: squeeze_torque(robot_c, grasp, qc, q, v, 2.0), 150)
    assert "stick" in recs[-1].states


def test_unconverged_solves_fail_alike(native_module, paper):
    robot, grasp, q_hold, _ = paper
    plant = ContactPlant(
        robot, grasp, step=PERIOD, grasp_start=0.0, grasp_q=q_hold, max_iterations=1, max_unconverged=3
    )
    plant.reset(q_hold, np.zeros(robot.nv))
    native = native_module.NativeContactPlant(plant.model, plant.parameters())
    native.reset(plant.q, plant.v)
    u = squeeze_torque(robot, grasp, q_hold, q_hold, np.zeros(robot.nv), 2.0)
    outcomes = []
    for k in range(5):
        nat = native.period(k * PERIOD, 1, u, np.zeros((1, robot.nv)))
        try:
            py = plant.advance(k * PERIOD, PERIOD, u)
        except PhysicsError as err:
            assert nat is None
            assert str(unconverged_error(native.fail_streak, native.fail_residual, native.fail_time)) == str(err)
            outcomes.append("error")
            break
        assert nat is not None and nat["unconverged"] == py.unconverged == 1
        outcomes.append("unconverged")
    assert outcomes == ["unconverged", "unconverged", "error"]


def test_bad_parameters_are_refused(native_module, paper):
    robot, grasp, q_hold, _ = paper
    plant = ContactPlant(robot, grasp, step=PERIOD, grasp_start=0.0, grasp_q=q_hold)
    params = plant.parameters()
    with pytest.raises(Exception, match="joint index out of range"):  # the robot alone: no box joint
        native_module.NativeContactPlant(robot.model, params)
    with pytest.raises(Exception, match="robot plus a free-flying box"):
        native_module.NativeContactPlant(plant.model, dataclasses.replace(params, nq_robot=robot.nq - 1))
    with pytest.raises(Exception, match="offsets"):
        native_module.NativeContactPlant(plant.model, dataclasses.replace(params, offsets=np.zeros(3)))
    # The unit that binds the plant takes its model as an object (model_arg.hpp): a wrong one is named.
    with pytest.raises(TypeError, match="expected a pinocchio.Model, got RobotModel"):
        native_module.NativeContactPlant(robot, params)


def loop_run(engine: str, safety: float, duration: float, contact: dict | None = None):
    scn = Scenario().with_options(simulation={"duration": duration})
    p = prepare(scn)
    from dsc_framework.config.build import build_disturbance

    grasp = dataclasses.replace(p.grasp, safety=safety)
    plant = Plant(p.model, grasp, build_disturbance(scn, p.model), "contact", contact=contact)
    ctrl = make_controller("dsc", p.model, 1.0 / scn.simulation.control_rate)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = simulate(
            plant,
            ctrl,
            p.reference,
            p.q0,
            p.v0,
            tool_frames=list(scn.robot.tool_frames),
            expected_grasp=grasp,
            engine=engine,
        )
    return r, [w.message for w in caught if isinstance(w.message, LoadEventWarning)]


#: Every array a contact-plant run records, beyond the signals.
RECORDS = ("q", "v", "tip_positions", "load_position", "contact_forces", "friction_use")


def largest_force(r) -> float:
    return max(1.0, float(np.abs(r.signals["contact_normal"]).max()))


@pytest.mark.parametrize("contact", [None, {"stick_step": "auto"}], ids=["steps", "stick_steps"])
def test_a_held_run_agrees_between_engines(native_module, contact):
    """The paper's scenario with its disturbance, 1.5 times the squeeze, to
    2.3 s: the box is held, the contact problem has one solution at every step
    after the support lets go, and every recorded array agrees within the
    tolerances tied to the solver's (measured: q within 2.4e-12 rad, the
    contact forces within 3.3e-6 N of 37 N, the same iteration counts on every
    tick, the slip 0.351 um on both). With the auto stick step (1 ms: one
    stick step per period once the support let go) as well, and the plant
    steps of every period alike."""
    (a, ev_a), (b, ev_b) = loop_run("python", 1.5, 2.3, contact), loop_run("native", 1.5, 2.3, contact)
    assert a.meta["engine"] == "python" and b.meta["engine"] == "native"
    force = 10 * TOL * largest_force(a)
    bounds = {
        "q": TOL * PERIOD,
        "v": TOL,
        "tip_positions": TOL * PERIOD,
        "load_position": TOL * PERIOD,
        "contact_forces": force,  # the recorded forces on the tips, normal and tangential parts
        "friction_use": 10 * TOL,
        "load_quaternion": TOL * PERIOD,
        "load_twist": TOL,
        "contact_normal": force,
        "contact_tangential": force,
        "contact_slip_speed": TOL,
        "contact_violation": TOL * PERIOD,
        "solver_residual": TOL,
        "support_force": force,
    }
    for name, bound in bounds.items():
        x = getattr(a, name) if name in RECORDS else a.signals[name]
        y = getattr(b, name) if name in RECORDS else b.signals[name]
        np.testing.assert_allclose(y, x, rtol=0, atol=bound, err_msg=name)
    for name in ("contact_state", "load_supported", "solver_iterations", "contact_steps"):
        np.testing.assert_array_equal(a.signals[name], b.signals[name], err_msg=name)
        assert a.signals[name].dtype == b.signals[name].dtype
    assert set(a.signals) == set(b.signals)
    k0 = int(np.flatnonzero(a.grasp_active)[0])
    steps = a.signals["contact_steps"]
    assert (steps[: k0 + 1] == 0).all() and steps[k0 + 1] == 5  # the support holds the box in the first period
    assert (steps[k0 + 20 :] == (5 if contact is None else 1)).all()
    assert mt.max_load_slip(b) == pytest.approx(mt.max_load_slip(a), rel=1e-6)
    assert mt.load_slips(a) == mt.load_slips(b) == [] and mt.load_dropped(a) is mt.load_dropped(b) is None
    assert ev_a == ev_b == []


def test_a_slipping_run_agrees_between_engines(native_module):
    """0.8 of the squeeze: the box slides on the cones' edges from the grasp
    on, where the engines' round-off (the solver's tolerance) grows. Measured
    on this run: q within 3.4e-7 rad, the box within 3.6e-6 m, the contact
    forces within 0.17 N, the states alike on 99.6 % of the ticks, the slip
    37.620 and 37.625 mm, 295 slip ticks on both; bounds about 30 times those
    (the slip 10 times, the count within 2 %)."""
    (a, ev_a), (b, ev_b) = loop_run("python", 0.8, 2.3), loop_run("native", 0.8, 2.3)
    for name, bound in (("q", 1e-5), ("tip_positions", 1e-5), ("load_position", 1e-4), ("contact_forces", 5.0)):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=bound, err_msg=name)
    np.testing.assert_allclose(b.signals["load_quaternion"], a.signals["load_quaternion"], rtol=0, atol=5e-4)
    np.testing.assert_allclose(b.signals["contact_normal"], a.signals["contact_normal"], rtol=0, atol=5.0)
    np.testing.assert_allclose(b.signals["contact_tangential"], a.signals["contact_tangential"], rtol=0, atol=5.0)
    np.testing.assert_allclose(b.friction_use, a.friction_use, rtol=0, atol=0.5)
    same_state = (a.signals["contact_state"] == b.signals["contact_state"]).all(axis=1).mean()
    assert same_state > 0.99
    np.testing.assert_array_equal(a.signals["load_supported"], b.signals["load_supported"])
    assert mt.max_load_slip(b) == pytest.approx(mt.max_load_slip(a), rel=1.5e-3)
    assert mt.slip_ticks(b).size == pytest.approx(mt.slip_ticks(a).size, rel=0.02)
    assert mt.load_dropped(a) is mt.load_dropped(b) is None
    assert [e.event for e in ev_a] == [e.event for e in ev_b] == ["slip"]
    assert [e.time for e in ev_a] == pytest.approx([e.time for e in ev_b], abs=2e-3)
