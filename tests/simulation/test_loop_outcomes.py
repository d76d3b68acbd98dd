"""A run's outcome is data: a controller that raises, returns a bad torque or
acceleration, or writes into what it is given ends its run as a result naming
the controller and the tick, the same on both engines; a run that loses its
track says where (the lost-tracking metric on hand-made series)."""

from __future__ import annotations

import numpy as np
import pytest

from dsc_framework import RobotModel, urdf_path
from dsc_framework.config import Scenario, SimulationSection, prepare, run
from dsc_framework.config.build import build_controller
from dsc_framework.control import Controller
from dsc_framework.errors import ControllerFailed, RunFailedWarning, TrackingLostWarning
from dsc_framework.results import metrics as mt
from dsc_framework.results.result import SimulationResult
from dsc_framework.simulation import Plant, RunReference, simulate, tick_times

#: The tick at which the test controllers misbehave.
BAD_TICK = 7


class Misbehaving(Controller):
    """A PD outer law (through the shared inverse dynamics) that, from tick
    ``BAD_TICK`` on, does ``what``."""

    name = "bad"

    def __init__(self, model: RobotModel, dt: float, what: str = "raise") -> None:
        super().__init__(model, dt)
        self.what = what
        self.k = 0

    def reset(self) -> None:
        self.k = 0

    def outer_law(self, q, v, q_ref, v_ref, a_ref):
        if self.k < BAD_TICK:
            return a_ref - 100.0 * (v - v_ref) - 2500.0 * (q - q_ref)
        return _misbehave(self.what, q, self.model.nv)

    def advance(self, q, v, q_ref, v_ref, a_ref) -> None:
        self.k += 1


class MisbehavingTorque(Misbehaving):
    """The same, with its own torque law (the Python path on either engine)."""

    name = "bad_torque"

    def torque_unchecked(self, q, v, q_ref, v_ref, a_ref, items=()):
        if self.k < BAD_TICK:
            return self.model.inverse_dynamics(q, v, self.outer_law(q, v, q_ref, v_ref, a_ref))
        return _misbehave(self.what, q, self.model.nv)


def _misbehave(what: str, q: np.ndarray, nv: int):
    if what == "raise":
        raise RuntimeError("my law broke")
    if what == "exit":
        raise SystemExit(0)
    if what == "write":
        q[0] = 5.0  # the measured state is the controller's to read, not to move
    return {
        "none": None,
        "string": "torque",
        "scalar": 3.0,
        "shape": np.zeros(nv + 1),
        "nan": np.full(nv, np.nan),
        "inf": np.array([np.inf] + [0.0] * (nv - 1)),
        "write": np.zeros(nv),
    }[what]


#: What each misbehaviour's message says.
MESSAGES = {
    "raise": "it raised RuntimeError: my law broke",
    "exit": "it raised SystemExit",
    "write": "read-only",
    "none": "is None, not 4 numbers|has a scalar",
    "string": "is 'torque', not 4 numbers",
    "scalar": r"has a scalar, not \(4,\): 3\.0",
    "shape": r"has shape \(5,\), not \(4,\)",
    "nan": r"is not finite \(nan at index 0\): the controller returned it",
    "inf": r"is not finite \(inf at index 0\): the controller returned it",
}


@pytest.fixture(scope="module")
def paper():
    return prepare(Scenario(simulation=SimulationSection(plant_load="actual", duration=0.05)))


def _engines(native_build) -> list[str]:
    return ["python", "native"] if native_build[0] is not None else ["python"]


@pytest.mark.parametrize("what", sorted(MESSAGES))
@pytest.mark.parametrize("cls", [Misbehaving, MisbehavingTorque])
def test_a_controllers_failure_ends_its_run_as_a_result(paper, native_build, cls, what: str) -> None:
    messages = []
    for engine in _engines(native_build):
        ctrl = cls(paper.model.copy(), 1e-3, what=what)
        with pytest.warns(RunFailedWarning, match=f"controller '{cls.name}' failed at t = 0.007 s \\(tick 7\\)"):
            r = run(paper, ctrl, engine=engine)
        assert r.success is False and r.meta["engine"] == engine
        assert r.meta["failure"] == {"kind": "controller", "time": 0.007, "tick": BAD_TICK, "message": r.message}
        assert r.t.size == BAD_TICK  # the rows before the failing tick, complete
        assert np.all(np.isfinite(r.tau)) and np.abs(r.q[:, 0]).max() < 1.0  # nothing was teleported
        assert mt.outcome(r) == "failed" and mt.summary_record(r)["outcome"] == "failed"
        messages.append(r.message)
        with pytest.raises(ControllerFailed, match=MESSAGES[what]) as err:
            run(paper, cls(paper.model.copy(), 1e-3, what=what), engine=engine, on_failure="raise")
        assert (err.value.controller, err.value.tick, err.value.time) == (cls.name, BAD_TICK, 0.007)
    assert len(set(messages)) == 1  # the engines say the same


def test_keyboard_interrupt_from_a_controller_is_an_interrupt(paper) -> None:
    class Interrupting(Misbehaving):
        def outer_law(self, q, v, q_ref, v_ref, a_ref):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run(paper, Interrupting(paper.model.copy(), 1e-3), engine="python")


def test_the_reference_is_read_only_for_a_controller(paper) -> None:
    class Rewriting(Misbehaving):
        def outer_law(self, q, v, q_ref, v_ref, a_ref):
            a_ref[:] = 1e3
            return a_ref

    before = paper.reference.a.copy()
    with pytest.warns(RunFailedWarning, match="read-only"):
        r = run(paper, Rewriting(paper.model.copy(), 1e-3), engine="python")
    assert r.meta["failure"]["tick"] == 0 and r.t.size == 1  # the first row is kept
    assert np.array_equal(paper.reference.a, before)


def test_a_controller_gets_its_own_model(paper) -> None:
    """A controller that changes its model (here: gravity) changes only its own."""
    scn = paper.scenario.with_options(controllers={"run": ("ctc",)})
    nominal = run(paper, "ctc", engine="python")
    ctrl_model = paper.model.copy()
    ctrl = build_controller(scn, "ctc", ctrl_model)
    ctrl_model.model.gravity.linear = np.array([0.0, 0.0, -20.0])  # the controller's own business
    run(paper, ctrl, engine="python")
    assert np.array_equal(paper.model.model.gravity.linear, np.array([0.0, 0.0, -9.81]))
    again = run(paper, "ctc", engine="python")
    assert np.array_equal(again.q, nominal.q)


# ---------------------------------------------------------------- lost tracking on hand-made series


def _series(e: np.ndarray, tip: np.ndarray | None = None) -> SimulationResult:
    """A result whose joint error is ``e`` (N, nv) and tip error ``tip`` (N, F) [m] (along x)."""
    N, nv = e.shape
    t = np.arange(N) * 1e-3
    F = 0 if tip is None else tip.shape[1]
    tips = np.zeros((N, F, 3))
    ref = np.zeros((N, F, 3))
    if tip is not None:
        tips[:, :, 0] = tip
    z = np.zeros((N, nv))
    return SimulationResult(
        t=t,
        q=e.copy(),
        v=z,
        q_ref=z,
        v_ref=z,
        a_ref=z,
        tau=z,
        disturbance=z,
        tip_positions=tips,
        tip_references=ref,
        load_position=np.full((N, 3), np.nan),
        load_reference=np.full((N, 3), np.nan),
        contact_forces=np.zeros((N, 2, 3)),
        friction_use=np.zeros((N, 2)),
        grasp_active=np.zeros(N, bool),
        lyapunov=np.full(N, np.nan),
        meta={"robot": {"joint_names": [f"j{i}" for i in range(nv)]}, "tool_frames": [f"f{i}" for i in range(F)]},
    )


def test_tracking_lost_on_hand_made_series() -> None:
    e = np.zeros((10, 3))
    assert mt.tracking_lost(_series(e)) is False
    e[4:, 1] = 0.15
    e[6:, 2] = -0.25  # |e| = 0.25 > 0 + 0.2 first at tick 6, joint j2
    e[8:, 1] = 0.3  # later: not the first
    lost = mt.tracking_lost(_series(e))
    assert lost == {"time": 0.006, "tick": 6, "joint": "j2", "error": 0.25, "bound": 0.2}
    assert mt.tracking_lost(_series(e), joint_bound=0.26) == {
        "time": 0.008,
        "tick": 8,
        "joint": "j1",
        "error": 0.3,
        "bound": 0.26,
    }
    assert mt.tracking_lost(_series(e), joint_bound=0.5) is False


def test_tracking_lost_is_relative_to_the_start() -> None:
    """A run that starts 1 rad off and converges is not lost; one that grows past 1 + bound is."""
    e = np.zeros((10, 2))
    e[:, 0] = np.linspace(1.0, 0.0, 10)
    assert mt.tracking_lost(_series(e)) is False
    e[9, 0] = 1.21
    assert mt.tracking_lost(_series(e))["tick"] == 9
    assert mt.tracking_lost(_series(e))["bound"] == pytest.approx(1.2)


def test_tracking_lost_by_a_tool_frame() -> None:
    e = np.zeros((10, 1))
    tip = np.zeros((10, 2))
    tip[:, 0] = 0.01
    tip[5:, 1] = 0.099
    assert mt.tracking_lost(_series(e, tip)) is False
    tip[7, 1] = 0.101
    assert mt.tracking_lost(_series(e, tip)) == {"time": 0.007, "tick": 7, "frame": "f1", "error": 0.101, "bound": 0.1}
    tip[3, 0] = 0.12  # 0.11 above its start of 0.01: earlier, frame f0
    lost = mt.tracking_lost(_series(e, tip))
    assert (lost["tick"], lost["frame"]) == (3, "f0") and lost["bound"] == pytest.approx(0.11)


def test_tracking_lost_bounds_must_be_positive() -> None:
    with pytest.raises(ValueError, match="joint_bound must be a number > 0, got 0"):
        mt.tracking_lost(_series(np.zeros((3, 1))), joint_bound=0)


def test_a_lost_run_warns_and_says_so_in_its_summary() -> None:
    robot = RobotModel.from_urdf(urdf_path())
    t = tick_times(0.1, 1000.0)
    n = t.size
    zero = np.zeros((n, 4))
    ref = RunReference(
        t, zero, zero, zero, np.zeros((n, 0, 3)), np.full((n, 3), np.nan), np.zeros((n, 3)), np.zeros(n, bool)
    )

    class Push(Controller):
        name = "push"

        def outer_law(self, q, v, q_ref, v_ref, a_ref):
            return np.array([200.0, 0.0, 0.0, 0.0])  # 0.5 a t^2 = 0.2 rad at t = 44.7 ms

    r = simulate(Plant(robot), Push(robot, 1e-3), ref, np.zeros(4), np.zeros(4), engine="python")
    lost = mt.tracking_lost(r)
    assert lost and lost["joint"] == robot.joint_names[0] and 0.044 < lost["time"] < 0.047
    s = mt.summary_record(r)
    assert s["outcome"] == "lost" and s["tracking_lost"] == lost and s["failure"] is None
    r.meta["tracking_bounds"] = {"joint_error_rad": 10.0, "tip_error_m": 1.0}  # the run's own bounds count
    assert mt.summary_record(r)["outcome"] == "tracked"


def test_config_run_tells_a_lost_track_once(paper) -> None:
    scn = paper.scenario.with_options(metrics={"lost_joint_error": 1e-4}, simulation={"duration": 0.05})
    p = prepare(scn)
    with pytest.warns(TrackingLostWarning, match=r"lost the track at t = 0\.\d+ s: joint '.*' is .* rad off") as rec:
        r = run(p, "dsc", engine="python")
    assert len([w for w in rec if issubclass(w.category, TrackingLostWarning)]) == 1
    assert r.meta["tracking_bounds"] == {"joint_error_rad": 1e-4, "tip_error_m": 0.24}  # the paper's, stated
    assert mt.summary_record(r)["outcome"] == "lost"
