"""The compiled loop (``loop.hpp``) against the Python tick loop, run by run.

With the native engine, a built-in controller's ticks run in compiled code
(``simulate(loop="auto")``); ``loop="python"`` runs the same controller through
the Python loop on the same native plant. Both must record the same run:
every array of the result, the signals, the outcome and its message, on the
"actual", "reference" and "contact" plants, with torque limits, substeps and a
mismatched model, on robots with nq != nv, and when the run diverges, the
controller's output is not finite or the plant fails (the laws one by one:
``test_native_laws.py``).
"""

from __future__ import annotations

import numpy as np
import pytest

from dsc_framework import InputError, RobotModel, SimulationDiverged
from dsc_framework.config import LoadSection, PlantSection, ReferenceSection, Scenario, SimulationSection, prepare, run
from dsc_framework.control import make_controller
from dsc_framework.control.dynamic_surface import DynamicSurface
from dsc_framework.errors import ControllerFailed, GraspUnbounded, PhysicsError
from dsc_framework.physics.disturbance import MultiSine
from dsc_framework.results.result import _ARRAYS as ARRAYS  # every array a result records
from dsc_framework.simulation import Plant, RunReference, simulate, tick_times


def assert_same_run(a, b, tol: float = 1e-12) -> None:
    """``a`` (the Python loop) and ``b`` (the compiled loop) record the same run."""
    assert a.meta["loop"] == "python" and b.meta["loop"] == "compiled"
    assert a.meta["engine"] == b.meta["engine"] == "native"
    assert (a.success, a.message, a.meta["failure"]) == (b.success, b.message, b.meta["failure"])
    pairs = [(name, getattr(a, name), getattr(b, name)) for name in ARRAYS]
    assert sorted(a.signals) == sorted(b.signals)
    pairs += [(f"signals[{n}]", a.signals[n], b.signals[n]) for n in a.signals]
    if a.q_error is not None or b.q_error is not None:
        pairs.append(("q_error", a.q_error, b.q_error))
    for name, x, y in pairs:
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        assert x.shape == y.shape, name
        finite = np.isfinite(x)
        assert np.array_equal(x[~finite], y[~finite], equal_nan=True), name  # the same NaN and inf entries
        x, y = x[finite], y[finite]
        scale = max(1.0, float(np.max(np.abs(x)))) if x.size else 1.0
        assert (float(np.max(np.abs(x - y))) if x.size else 0.0) <= tol * scale, name


def both_loops(prepared, controller, **kw):
    """(the Python loop, the compiled loop) of one run on the native engine."""
    a = run(prepared, controller, engine="native", loop="python", **kw)
    b = run(prepared, controller, engine="native", **kw)
    return a, b


@pytest.fixture(scope="module")
def paper_actual():
    return prepare(Scenario(simulation=SimulationSection(plant_load="actual", duration=2.3)))


@pytest.mark.parametrize("load", ["actual", "reference"])
@pytest.mark.parametrize("controller", ["dsc", "smc", "ctc"])
def test_paper_runs_agree(native_module, load: str, controller: str) -> None:
    p = prepare(Scenario(simulation=SimulationSection(plant_load=load, duration=2.3)))  # the grasp from 2 s
    a, b = both_loops(p, controller)
    assert_same_run(a, b)
    assert b.grasp_active.any() and np.all(b.friction_use[b.grasp_active] > 0)


@pytest.mark.parametrize("controller", ["rbf_dsc", "adaptive"])
def test_learning_controllers_agree_with_their_signals(native_module, paper_actual, controller: str) -> None:
    a, b = both_loops(paper_actual, controller)
    assert_same_run(a, b)
    name = "weights" if controller == "rbf_dsc" else "theta_hat"
    assert np.abs(np.diff(b.signals[name], axis=0)).max() > 0  # they learned, and it was recorded


@pytest.mark.parametrize("controller", ["dsc", "smc"])
def test_contact_runs_agree(native_module, controller: str) -> None:
    """The contact plant: the approach on RK4, the hand-over at the grasp tick, then the contact steps."""
    p = prepare(Scenario(simulation=SimulationSection(plant_load="contact", duration=2.2)))
    a, b = both_loops(p, controller)
    assert_same_run(a, b)
    assert (b.signals["load_supported"][-20:] == 0).all()  # released into the contacts


def test_contact_stick_steps_agree(native_module) -> None:
    """The contact plant with stick steps ([simulation] contact_stick_step = "auto"): the
    longer steps and the retaken ones happen inside the plant's period, alike under both loops."""
    p = prepare(Scenario(simulation=SimulationSection(plant_load="contact", duration=2.6, contact_stick_step="auto")))
    a, b = both_loops(p, "dsc")
    assert_same_run(a, b)
    steps = b.signals["contact_steps"][b.grasp_active]
    assert steps.min() < steps.max()  # some periods took stick steps, others the contact step


def test_torque_limit_substeps_and_mismatch_agree(native_module) -> None:
    p = prepare(
        Scenario(simulation=SimulationSection(duration=2.2, torque_limit=300.0, substeps=3, plant_load="actual"))
    )
    plant = PlantSection(link_mass_factor=1.2, joint_damping_factor=0.5, load_mass_factor=1.3)
    for controller in ("smc", "dsc"):
        a, b = both_loops(p, controller, plant=plant)
        assert_same_run(a, b)
        assert np.any(np.abs(b.signals["tau_applied"]) == 300.0)  # the saturation acted


def test_armature_agrees(native_module) -> None:
    """[robot] armature (Pinocchio's model.armature) on the controller's model and
    the plant: the compiled law reads it as the Python one does, on the contact plant."""
    base = Scenario(simulation=SimulationSection(plant_load="contact", duration=2.2))
    plain = prepare(base)
    p = prepare(base.with_options(robot={"armature": {n: 0.05 for n in plain.model.joint_names}}))
    assert np.all(p.model.armature > 0)
    for controller in ("dsc", "smc", "ctc"):
        a, b = both_loops(p, controller)
        assert_same_run(a, b)
        c = run(plain, controller, engine="native")
        assert np.abs(c.tau - b.tau).max() > 1e-6, controller  # the armature changed the run


def _hold(robot: RobotModel, t: np.ndarray, q_ref: np.ndarray) -> RunReference:
    n = t.size
    return RunReference(
        t,
        np.tile(q_ref, (n, 1)),
        np.zeros((n, robot.nv)),
        np.zeros((n, robot.nv)),
        np.full((n, 1, 3), np.nan),
        np.full((n, 3), np.nan),
        np.zeros((n, 3)),
        np.zeros(n, dtype=bool),
    )


@pytest.mark.parametrize("fixture", ["spatial_arm", "floating_robot"])
@pytest.mark.parametrize("controller", ["dsc", "smc", "ctc", "adaptive"])
def test_other_robots_agree(native_module, fixture: str, controller: str, request: pytest.FixtureRequest) -> None:
    """nq != nv (a continuous joint, a free-flyer): the error on the manifold, the step on it."""
    robot: RobotModel = request.getfixturevalue(fixture)
    rng = np.random.default_rng(5)
    t = tick_times(0.3, 1000.0)
    q_ref = robot.random_configuration(rng)
    q0 = robot.integrate(q_ref, rng.uniform(-0.1, 0.1, robot.nv))
    out = []
    gains = {"lam": 5.0, "kd": 2.0, "gamma": 0.5} if controller == "adaptive" else {}  # its defaults: too stiff here
    for loop in ("python", "auto"):
        ctrl = make_controller(controller, robot.copy(), 1e-3, **gains)
        plant = Plant(robot, None, MultiSine(robot.nv, 0.3))
        out.append(simulate(plant, ctrl, _hold(robot, t, q_ref), q0, np.zeros(robot.nv), tool_frames=["flange"],
                            substeps=2, engine="native", loop=loop))  # fmt: skip
    assert_same_run(*out)
    assert out[1].q_error is not None and np.abs(out[1].q_error[-1] - out[1].q_error[0]).max() > 1e-3  # it acted


def test_divergence_agrees(native_module, paper_actual) -> None:
    """kd dt > 2: the sampled loop is unstable; |v| passes 50 rad/s at tick 37."""
    ctrl = lambda: make_controller("ctc", paper_actual.model.copy(), 1e-3, kp=1000.0, kd=2300.0)  # noqa: E731
    runs = []
    for loop in ("python", "compiled"):
        kw = {"engine": "native", "loop": loop, "max_velocity": 50.0}
        r = simulate(Plant(paper_actual.model, paper_actual.grasp), ctrl(), paper_actual.reference,
                     paper_actual.q0 + 0.05, paper_actual.v0, on_failure="return", **kw)  # fmt: skip
        runs.append(r)
        with pytest.raises(SimulationDiverged, match=r"\|v\| > 50") as err:
            simulate(Plant(paper_actual.model, paper_actual.grasp), ctrl(), paper_actual.reference,
                     paper_actual.q0 + 0.05, paper_actual.v0, **kw)  # fmt: skip
        assert str(err.value) == r.message
    a, b = runs
    assert a.meta["failure"]["kind"] == "diverged" and a.t.size == 37
    assert_same_run(a, b)


def test_non_finite_acceleration_agrees(native_module, paper_actual) -> None:
    """A NaN in the reference reaches the law: the same ControllerFailed, the same tick."""
    ref = paper_actual.reference
    bad = RunReference(**{**ref.__dict__, "a": ref.a.copy(), "v": ref.v.copy()})
    bad.a[9, 2] = np.nan  # smc and ctc read a_ref
    bad.v[9, 2] = np.nan  # dsc reads v_ref
    for controller in ("smc", "ctc", "dsc"):
        runs = []
        for loop in ("python", "compiled"):
            ctrl = make_controller(controller, paper_actual.model.copy(), 1e-3)
            plant = Plant(paper_actual.model, paper_actual.grasp)
            r = simulate(
                plant, ctrl, bad, paper_actual.q0, paper_actual.v0, on_failure="return", engine="native", loop=loop
            )
            runs.append(r)
        a, b = runs
        assert_same_run(a, b)
        assert a.meta["failure"] == {"kind": "controller", "time": 0.009, "tick": 9, "message": a.message}
        assert "its acceleration (outer_law) is not finite (nan at index 2): the controller returned it" in b.message
        with pytest.raises(ControllerFailed, match=r"tick 9"):
            ctrl = make_controller(controller, paper_actual.model, 1e-3)
            simulate(Plant(paper_actual.model, paper_actual.grasp), ctrl, bad, paper_actual.q0, paper_actual.v0)


def test_controller_failure_at_the_first_tick_agrees(native_module, paper_actual) -> None:
    """Failing at tick 0: the one row kept, the learning controller's signals not recorded (as in Python)."""
    ref = paper_actual.reference
    bad = RunReference(**{**ref.__dict__, "v": ref.v.copy()})
    bad.v[0, 0] = np.inf
    runs = []
    for loop in ("python", "compiled"):
        ctrl = make_controller("rbf_dsc", paper_actual.model.copy(), 1e-3)
        plant = Plant(paper_actual.model, paper_actual.grasp)
        runs.append(simulate(plant, ctrl, bad, paper_actual.q0, paper_actual.v0, on_failure="return", engine="native",
                             loop=loop))  # fmt: skip
    assert_same_run(*runs)
    assert runs[1].t.size == 1 and "weights" not in runs[1].signals


def test_unbounded_squeeze_agrees(native_module) -> None:
    p = prepare(
        Scenario(
            reference=ReferenceSection(path="arc"),
            simulation=SimulationSection(duration=3.0, plant_load="actual"),
            load=LoadSection(safety=1.6),
        )
    )
    a, b = both_loops(p, "dsc")
    assert_same_run(a, b)
    assert b.meta["failure"]["kind"] == "physics" and "no bounded squeeze force" in b.message
    with pytest.raises(GraspUnbounded, match="no bounded squeeze force"):
        run(p, "dsc", engine="native", on_failure="raise")


def test_unconverged_contact_solve_agrees(native_module) -> None:
    """The contact solver gives up after the grasp tick: the same PhysicsError, the same tick."""
    p = prepare(Scenario(simulation=SimulationSection(plant_load="contact", duration=2.1)))
    runs = []
    for loop in ("python", "compiled"):
        plant = Plant(p.model, p.grasp, None, "contact", contact={"max_iterations": 1, "max_unconverged": 3})
        ctrl = make_controller("dsc", p.model.copy(), 1e-3)
        runs.append(simulate(plant, ctrl, p.reference, p.q0, p.v0, tool_frames=["arm1_tip", "arm2_tip"],
                             on_failure="return", engine="native", loop=loop))  # fmt: skip
    a, b = runs
    assert_same_run(a, b)
    assert b.meta["failure"]["kind"] == "physics" and "did not converge for 3 steps" in b.message
    assert b.meta["failure"]["tick"] >= int(np.argmax(p.reference.grasp))
    with pytest.raises(PhysicsError, match="did not converge"):
        simulate(Plant(p.model, p.grasp, None, "contact", contact={"max_iterations": 1, "max_unconverged": 3}),
                 make_controller("dsc", p.model, 1e-3), p.reference, p.q0, p.v0, engine="native")  # fmt: skip


def test_progress_is_called_at_the_same_ticks(native_module, paper_actual) -> None:
    calls: dict[str, list] = {"python": [], "auto": []}
    for loop, seen in calls.items():
        run(paper_actual, "dsc", engine="native", loop=loop, progress=lambda k, n, seen=seen: seen.append((k, n)))
    assert calls["python"] == calls["auto"] and calls["auto"][:2] == [(0, 2301), (200, 2301)]


def test_controller_state_after_the_run_agrees(native_module, paper_actual) -> None:
    ctrls = {}
    for loop in ("python", "compiled"):
        ctrls[loop] = make_controller("rbf_dsc", paper_actual.model.copy(), 1e-3)
        run(paper_actual, ctrls[loop], engine="native", loop=loop)
    a, b = ctrls["python"], ctrls["compiled"]
    np.testing.assert_allclose(b.x2d, a.x2d, rtol=1e-12, atol=1e-12)  # type: ignore[attr-defined]
    np.testing.assert_allclose(b.weights, a.weights, rtol=1e-12, atol=1e-12)  # type: ignore[attr-defined]
    assert b.lyapunov() == pytest.approx(a.lyapunov(), rel=1e-12)


class HalfOuterLaw(DynamicSurface):
    """A user's DSC that replaces the outer law: its own law runs, in Python."""

    def outer_law(self, q, v, q_ref, v_ref, a_ref):
        return 0.5 * super().outer_law(q, v, q_ref, v_ref, a_ref)


def test_a_subclass_with_its_own_law_keeps_the_python_loop(native_module, paper_actual) -> None:
    own = run(paper_actual, HalfOuterLaw(paper_actual.model.copy(), 1e-3), engine="native")
    base = run(paper_actual, DynamicSurface(paper_actual.model.copy(), 1e-3), engine="native")
    assert own.meta["loop"] == "python" and base.meta["loop"] == "compiled"
    assert np.abs(own.tau - base.tau).max() > 1.0  # its law, not the built-in twin's
    with pytest.raises(InputError, match="has no compiled twin"):
        run(paper_actual, HalfOuterLaw(paper_actual.model.copy(), 1e-3), engine="native", loop="compiled")


def test_loop_choice_is_checked(native_build, paper_actual) -> None:
    with pytest.raises(InputError, match=r"loop must be one of \['auto', 'compiled', 'python'\], got 'fast'"):
        run(paper_actual, "dsc", loop="fast")
    with pytest.raises(InputError, match="the engine is 'python'"):
        run(paper_actual, "dsc", engine="python", loop="compiled")
    assert run(paper_actual, "dsc", engine="python").meta["loop"] == "python"
