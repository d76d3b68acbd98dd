"""Each law of the compiled plant step against its Python twin, function by function.

The native module exports one hook per law (``twin_forces``, ``twin_solve_coupled``,
``twin_rk4_step``, ``twin_inverse_dynamics``) that runs the very code of its
plant step on one state. Each is compared with the Python engine's function on
20 seeded random states, on several robots (nq != nv among them) where the law
involves the robot: a change to one side of a law fails here, not only end to end.
"""

from __future__ import annotations

import numpy as np
import pytest

from dsc_framework import RobotModel
from dsc_framework.errors import GraspUnbounded
from dsc_framework.physics.grasp import FrictionGrasp
from dsc_framework.simulation import Plant
from dsc_framework.simulation.python_plant import PythonStepper
from dsc_framework.simulation.stepper import PlantParameters, StepCode

STATES = 20

GRASPS = {
    "paper": FrictionGrasp(("a", "b"), mass=1.0, mu=0.35),
    "tilted": FrictionGrasp(
        ("a", "b"), mass=2.5, mu=0.6, normal=[0.6, 0.0, 0.8], gravity=[0.5, -1.0, -9.81], safety=1.4, squeeze_mu=0.5
    ),
}

# Two contact frames per robot (any two frames make a valid grasp for the formulas).
ROBOTS = {
    "paper_robot": ("arm1_tip", "arm2_tip"),
    "planar_arm": ("tool", "link1"),
    "spatial_arm": ("flange", "upper"),
    "floating_robot": ("flange", "upper"),
}


def close(x: object, y: object, tol: float = 1e-9) -> bool:
    a, b = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= tol * max(1.0, float(np.max(np.abs(a), initial=0.0)))))


def assert_forces_equal(native: tuple, a: np.ndarray, py) -> None:
    a_n, tip1, tip2, normal, use = native
    assert close(a_n, a)
    assert close(tip1, py.on_tips[0]) and close(tip2, py.on_tips[1])
    assert close(normal, py.normal) and close(use, py.friction_use)


@pytest.mark.parametrize("grasp_name", list(GRASPS))
def test_force_law_twin(native_module, grasp_name: str) -> None:
    grasp = GRASPS[grasp_name]
    rng = np.random.default_rng(11)
    accelerations = [rng.normal(size=3) * 8 for _ in range(STATES - 1)] + [grasp.gravity.copy()]  # last: f = 0
    for a in accelerations:
        assert_forces_equal(native_module.twin_forces(grasp.law, a), a, grasp.forces(a))


@pytest.mark.parametrize("grasp_name", list(GRASPS))
def test_coupled_solve_twin(native_module, grasp_name: str) -> None:
    grasp = GRASPS[grasp_name]
    rng = np.random.default_rng(12)
    outcomes = set()
    for i in range(STATES):
        B = rng.normal(size=(3, 3)) * (0.05 if i % 4 else 2.0)  # every fourth: light arms, maybe unbounded
        G1 = np.ascontiguousarray(0.05 * np.eye(3) + B @ B.T)
        G2 = np.ascontiguousarray(0.05 * np.eye(3) + 0.1 * (B - B.T))
        a0 = rng.normal(size=3) * 10
        first = 1.0 if i % 2 else -1.0
        code, gain, forces = native_module.twin_solve_coupled(grasp.law, a0, G1, G2, first)
        try:
            a, py = grasp.solve_coupled(a0, G1, G2, first)
        except GraspUnbounded as exc:
            assert code == StepCode.GRASP_UNBOUNDED and gain == pytest.approx(exc.loop_gain, rel=1e-12)
            outcomes.add("unbounded")
            continue
        assert code == StepCode.OK
        assert_forces_equal(forces, a, py)
        outcomes.add("solved")
    assert "solved" in outcomes


def _state(robot: RobotModel, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    return robot.random_configuration(rng), rng.uniform(-1, 1, robot.nv), rng.uniform(-3, 3, robot.nv)


@pytest.mark.parametrize("load", ["none", "actual", "reference"])
@pytest.mark.parametrize("robot_name", list(ROBOTS))
def test_rk4_step_twin(native_module, robot_name: str, load: str, request: pytest.FixtureRequest) -> None:
    robot: RobotModel = request.getfixturevalue(robot_name)
    grasp = None if load == "none" else FrictionGrasp(ROBOTS[robot_name], mass=0.2, mu=0.8)
    plant = Plant(robot, grasp, load="actual" if load == "none" else load)
    stepper = PythonStepper(plant)
    rng = np.random.default_rng(13)
    solved = 0
    for _ in range(STATES):
        q, v, u = _state(robot, rng)
        W = rng.uniform(-0.5, 0.5, (3, robot.nv))
        ref = rng.normal(size=(2, 3))
        ref6 = np.concatenate([ref, np.zeros((2, 3))], axis=1)
        held = grasp is not None
        plant.reset()
        code, gain, q_n, v_n, forces = native_module.twin_rk4_step(
            robot.model, plant.parameters, q, v, u, W, 1e-3, held, ref
        )
        try:
            q_p, v_p, f_p = stepper.rk4_step(q, v, u, W, 1e-3, held, ref6 if load == "reference" else None)
        except GraspUnbounded as exc:
            assert code == StepCode.GRASP_UNBOUNDED and gain == pytest.approx(exc.loop_gain, rel=1e-9)
            continue
        assert code == StepCode.OK
        assert close(q_n, q_p) and close(v_n, v_p)
        assert np.abs(np.asarray(v_n) - v).max() > 1e-6  # the step did something
        if load == "actual":
            assert f_p is not None
            assert close(forces[1], f_p.on_tips[0]) and close(forces[2], f_p.on_tips[1])
            assert close(forces[4], f_p.friction_use)
        solved += 1
    assert solved >= STATES // 2


@pytest.mark.parametrize("held", [False, True])
@pytest.mark.parametrize("robot_name", list(ROBOTS))
def test_inverse_dynamics_twin(native_module, robot_name: str, held: bool, request: pytest.FixtureRequest) -> None:
    robot: RobotModel = request.getfixturevalue(robot_name)
    frames = tuple(robot.frame_id(f) for f in ROBOTS[robot_name])
    params = PlantParameters(damping=robot.damping.astype(float), grasp_frames=frames, grasp=None, actual_load=False)
    rng = np.random.default_rng(14)
    for _ in range(STATES):
        q, v, a = _state(robot, rng)
        hat = rng.normal(size=(2, 3)) * 5
        items = tuple((f, np.concatenate([hat[i], np.zeros(3)])) for i, f in enumerate(frames)) if held else ()
        expected = robot.inverse_dynamics_unchecked(q, v, a, items)
        got = native_module.twin_inverse_dynamics(robot.model, params, q, v, a, hat if held else np.zeros(0))
        assert close(got, expected)


@pytest.mark.parametrize("load", ["none", "actual"])
def test_rk4_step_twin_with_armature(native_module, spatial_arm: RobotModel, load: str) -> None:
    # Pinocchio's ABA reads model.armature on both sides: the steps agree, and differ from the step without it.
    robot = spatial_arm.with_armature({name: 0.05 * (i + 1) for i, name in enumerate(spatial_arm.joint_names)})
    assert np.all(robot.armature > 0)
    grasp = None if load == "none" else FrictionGrasp(ROBOTS["spatial_arm"], mass=0.2, mu=0.8)
    plant = Plant(robot, grasp, load="actual")
    bare = PythonStepper(Plant(spatial_arm, grasp, load="actual"))
    stepper = PythonStepper(plant)
    rng = np.random.default_rng(15)
    compared = 0
    for _ in range(STATES):
        q, v, u = _state(robot, rng)
        W = rng.uniform(-0.5, 0.5, (3, robot.nv))
        ref = rng.normal(size=(2, 3))
        held = grasp is not None
        plant.reset()
        code, _, q_n, v_n, _ = native_module.twin_rk4_step(robot.model, plant.parameters, q, v, u, W, 1e-3, held, ref)
        try:
            q_p, v_p, _ = stepper.rk4_step(q, v, u, W, 1e-3, held, None)
            _, v_b, _ = bare.rk4_step(q, v, u, W, 1e-3, held, None)
        except GraspUnbounded:
            continue
        assert code == StepCode.OK
        assert close(q_n, q_p) and close(v_n, v_p)
        assert np.abs(np.asarray(v_p) - np.asarray(v_b)).max() > 1e-6  # the armature changed the step
        compared += 1
    assert compared >= STATES // 2
