"""The compiled plant step (dsc_framework.simulation.native) against the Python loop.

Both engines solve the same equations (eq. 8 by ABA, the grasp of eq. 3-7
with the "actual" load relation in closed form, RK4 with the torque held), so
every recorded array must coincide to round-off: on the paper's scenario in
both load modes, with substeps, torque limits, model and load mismatch, on
robots with nq != nv, at divergence and at the unbounded-squeeze error
(the laws one by one: ``test_native_twins.py``; the build and its cache:
``test_native_cache.py``).
"""

from __future__ import annotations

import numpy as np
import pytest

from dsc_framework import InputError, RobotModel, SimulationDiverged
from dsc_framework.config import LoadSection, PlantSection, ReferenceSection, Scenario, SimulationSection, prepare, run
from dsc_framework.control import make_controller
from dsc_framework.errors import GraspUnbounded, RunFailedWarning
from dsc_framework.physics.disturbance import MultiSine
from dsc_framework.physics.grasp import FrictionGrasp
from dsc_framework.simulation import Plant, RunReference, native, simulate, tick_times
from dsc_framework.simulation.stepper import RunTables, StepCode

ARRAYS = (
    "q",
    "v",
    "tau",
    "disturbance",
    "tip_positions",
    "load_position",
    "contact_forces",
    "friction_use",
    "lyapunov",
)


@pytest.fixture
def module(native_module):
    """The compiled module (built once per test run by conftest.py; the test is skipped without it)."""
    return native_module


def assert_same(a, b, atol: float = 1e-9) -> None:
    """Every recorded array of two results agrees to ``atol`` (relative to its scale)."""
    assert a.t.size == b.t.size
    assert a.meta["engine"] == "python" and b.meta["engine"] == "native"
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
        x, y = x[~np.isnan(x)], y[~np.isnan(y)]
        scale = max(1.0, float(np.max(np.abs(x)))) if x.size else 1.0
        diff = float(np.max(np.abs(x - y))) if x.size else 0.0
        assert diff <= atol * scale, (name, diff, scale)


def both(prepared, controller: str, **kw):
    return (run(prepared, controller, engine="python", **kw), run(prepared, controller, engine="native", **kw))


@pytest.mark.parametrize("load", ["actual", "reference"])
@pytest.mark.parametrize("controller", ["dsc", "smc", "ctc"])
def test_paper_scenario_same_in_both_engines(module, load: str, controller: str) -> None:
    p = prepare(Scenario(simulation=SimulationSection(plant_load=load, duration=2.6)))
    a, b = both(p, controller)
    assert_same(a, b)
    held = a.grasp_active
    assert held.any() and np.all(b.friction_use[held] > 0)  # the grasp was felt and recorded


def test_arc_path_substeps_and_safety_same(module) -> None:
    p = prepare(
        Scenario(
            reference=ReferenceSection(path="arc"),
            simulation=SimulationSection(duration=2.4, substeps=3, plant_load="actual"),
            load=LoadSection(safety=1.2),
        )
    )
    assert_same(*both(p, "dsc"))


def test_torque_limit_and_model_mismatch_same(module) -> None:
    p = prepare(Scenario(simulation=SimulationSection(duration=2.3, torque_limit=300.0, plant_load="actual")))
    assert p.torque_limit is not None
    plant = PlantSection(link_mass_factor=1.2, joint_damping_factor=0.5, load_mass_factor=1.3, load_mu_factor=0.7)
    kw = {"plant": plant}
    a, b = both(p, "smc", **kw)
    assert_same(a, b)
    assert np.nanmax(b.friction_use) > 1.0  # the lower true mu shows as slip in both


def test_unbounded_squeeze_same_error(module) -> None:
    p = prepare(
        Scenario(
            reference=ReferenceSection(path="arc"),
            simulation=SimulationSection(duration=3.0, plant_load="actual"),  # the closed-form load's limit
            load=LoadSection(safety=1.6),
        )
    )
    errors, kept = [], []
    for engine in ("python", "native"):
        with pytest.raises(GraspUnbounded, match="no bounded squeeze force") as err:
            run(p, "dsc", engine=engine, on_failure="raise")
        errors.append(err.value)
        with pytest.warns(RunFailedWarning, match="no bounded squeeze force"):
            kept.append(run(p, "dsc", engine=engine))  # the default: the failure is a result
    for r, e in zip(kept, errors, strict=True):
        assert r.success is False and r.message == str(e)
        assert r.meta["failure"]["kind"] == "physics" and r.meta["failure"]["time"] == e.time
        assert r.t[-1] < e.time  # truncated before the failing period
    a, b = errors
    assert str(a) == str(b) and a.time == b.time and a.time is not None and a.time >= 2.0  # while held
    assert a.loop_gain == pytest.approx(b.loop_gain, rel=1e-9) and a.loop_gain >= 1.0
    assert (a.mu, a.safety) == (b.mu, b.safety) == (0.35, 1.6)


class HeldTorque:
    """An open-loop torque (so only the integrator and the model remain)."""

    name = "held"

    def __init__(self, model: RobotModel, tau: np.ndarray) -> None:
        self.model, self.tau = model, tau

    def reset(self) -> None:
        pass

    def torque_unchecked(self, q, v, q_ref, v_ref, a_ref, items=()):
        return self.tau

    def lyapunov(self) -> float:
        return float("nan")

    def describe(self) -> dict:
        return {}


def _rest(robot: RobotModel, t: np.ndarray, frames: int) -> RunReference:
    n = t.size
    return RunReference(
        t,
        np.tile(robot.neutral(), (n, 1)),
        np.zeros((n, robot.nv)),
        np.zeros((n, robot.nv)),
        np.full((n, frames, 3), np.nan),
        np.full((n, 3), np.nan),
        np.zeros((n, 3)),
        np.zeros(n, dtype=bool),
    )


@pytest.mark.parametrize("fixture", ["spatial_arm", "floating_robot", "planar_arm"])
def test_open_loop_on_other_robots_same(module, fixture: str, request: pytest.FixtureRequest) -> None:
    """nq != nv (a continuous joint, a free-flyer): the step integrates on the manifold."""
    robot: RobotModel = request.getfixturevalue(fixture)
    rng = np.random.default_rng(1)
    tool = "flange" if "flange" in robot.frame_names else "tool"
    t = tick_times(0.3, 500.0)
    ref = _rest(robot, t, 1)
    q0 = robot.random_configuration(rng)
    v0 = rng.uniform(-1, 1, robot.nv)
    tau = rng.uniform(-2, 2, robot.nv)
    res = []
    for engine in ("python", "native"):
        plant = Plant(robot, None, MultiSine(robot.nv, 0.3))
        res.append(simulate(plant, HeldTorque(robot, tau), ref, q0, v0, tool_frames=[tool], substeps=2, engine=engine))
    assert_same(*res)
    assert np.abs(res[1].q[-1] - res[1].q[0]).max() > 1e-3  # it moved


def test_divergence_same(module, paper_robot: RobotModel) -> None:
    t = tick_times(0.2, 1000.0)
    ref = _rest(paper_robot, t, 0)
    ctrl = HeldTorque(paper_robot, np.array([1e9, 0, 0, 0]))
    out = []
    for engine in ("python", "native"):
        r = simulate(
            Plant(paper_robot),
            ctrl,
            ref,
            np.zeros(4),
            np.zeros(4),
            max_velocity=100.0,
            on_failure="return",
            engine=engine,
        )
        out.append(r)
        with pytest.raises(SimulationDiverged, match=r"diverged at t = 0\.00\d+ s"):
            simulate(Plant(paper_robot), ctrl, ref, np.zeros(4), np.zeros(4), max_velocity=100.0, engine=engine)
    assert out[0].t.size == out[1].t.size < t.size
    assert out[0].meta["message"] == out[1].meta["message"]
    np.testing.assert_allclose(out[0].q, out[1].q, rtol=1e-12, atol=1e-12)


def test_native_stepper_checks_its_arrays(module, paper_robot: RobotModel) -> None:
    grasp = FrictionGrasp(("arm1_tip", "arm2_tip"), mass=1.0, mu=0.35)
    stepper = native.NativeStepper(Plant(paper_robot, grasp), module)
    n, nv = 3, 4
    good = {
        "W": np.zeros((n - 1, 3, nv)),
        "W_last": np.zeros(nv),
        "H": np.full(n - 1, 1e-3),
        "held": np.zeros(n),
        "ref_forces": np.zeros((n, 2, 3)),
        "ref_use": np.zeros((n, 2)),
        "tool_frames": [paper_robot.frame_id("arm1_tip")],
        "substeps": 1,
        "hat_forces": np.zeros((n, 2, 3)),
        "hat_held": np.zeros(n),
    }
    stepper.reset(np.zeros(nv), np.zeros(nv), RunTables(**good))
    assert stepper.advance(0, np.zeros(4)).code == StepCode.OK
    with pytest.raises(ValueError, match="u: expected 4 numbers, got 3"):
        stepper.advance(1, np.zeros(3))
    with pytest.raises(ValueError, match="tick index out of range"):
        stepper.advance(7, np.zeros(4))
    stepper.close()
    for change, match in (
        ({"H": np.full(n - 1, 1e-3, dtype=np.float32)}, "H: expected float64 data"),
        ({"W": np.zeros((n, 3, nv))}, r"W: expected 24 numbers, got 36"),
        ({"tool_frames": [10_000]}, "tip frame index out of range"),
        ({"substeps": 0}, "substeps must be >= 1"),
    ):
        with pytest.raises(ValueError, match=match):
            stepper.reset(np.zeros(nv), np.zeros(nv), RunTables(**{**good, **change}))


def test_engine_names_and_default(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(InputError, match=r"unknown engine 'fast'; valid engines: \['auto', 'native', 'python'\]"):
        native.resolve_engine("fast")
    monkeypatch.setenv("DSC_FRAMEWORK_ENGINE", "Python")
    assert native.resolve_engine(None) == ("python", None)
    monkeypatch.setenv("DSC_FRAMEWORK_ENGINE", "turbo")
    with pytest.raises(InputError, match="DSC_FRAMEWORK_ENGINE='turbo' is not an engine"):
        native.resolve_engine(None)


def test_controller_side_unchanged_by_engine(module) -> None:
    """The engines differ only in the plant: the controller sees the same states."""
    p = prepare(Scenario(simulation=SimulationSection(duration=0.2)))
    ctrl = make_controller("dsc", p.model, 1e-3)
    a = simulate(Plant(p.model, p.grasp), ctrl, p.reference, p.q0, p.v0, engine="python")
    b = simulate(Plant(p.model, p.grasp), ctrl, p.reference, p.q0, p.v0, engine="native")
    assert_same(a, b)


@pytest.mark.parametrize("compiled", [True, False])
def test_controller_contract_in_both_engines(module, compiled: bool) -> None:
    """Per tick: the torque (compiled inverse dynamics only if the controller allows it),
    then ``advance`` with the tick's state and references; the numbers do not depend on the route."""
    p = prepare(Scenario(simulation=SimulationSection(duration=2.2)))  # the load is held from 2 s on
    ctc = type(make_controller("ctc", p.model, 1e-3))

    class Spy(ctc):  # type: ignore[misc, valid-type]
        compiled_inverse_dynamics = compiled

        def reset(self) -> None:
            super().reset()
            self.torque_calls, self.advanced = 0, []

        def torque_unchecked(self, *args):
            self.torque_calls += 1
            return super().torque_unchecked(*args)

        def advance(self, q, v, q_ref, v_ref, a_ref) -> None:
            self.advanced.append(np.concatenate([q, v, q_ref, v_ref, a_ref]))

    results = {}
    for engine in ("python", "native"):
        spy = Spy(p.model, 1e-3)
        r = simulate(Plant(p.model, p.grasp), spy, p.reference, p.q0, p.v0, engine=engine)
        n = r.t.size
        uses_python_torque = engine == "python" or not compiled
        assert spy.torque_calls == (n if uses_python_torque else 0)
        assert np.array_equal(np.array(spy.advanced), np.hstack([r.q, r.v, r.q_ref, r.v_ref, r.a_ref]))
        results[engine] = r
    assert_same(results["python"], results["native"])
    assert results["native"].grasp_active.any()
