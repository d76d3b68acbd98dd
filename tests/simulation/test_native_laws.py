"""Each built-in controller's compiled twin (``controllers.hpp``) against its Python class, method by method.

The native module's ``TwinLaw`` runs the very law the compiled loop runs, one
call at a time. For every twin (dsc with both filters, smc, ctc, rbf_dsc,
adaptive), on the paper's robot, a 3-DOF spatial arm with a continuous joint
(nq != nv) and the same arm on a floating base, a sequence of 20 seeded random
ticks (states, references and expected load forces) is fed to both: the
acceleration (outer law), the torque (through the shared inverse dynamics or the
law's own), the Lyapunov function, the signals and the state after ``advance``
must agree to 1e-12 (relative), tick after tick, so a change to one side of a
law fails here. The gains are per-joint random numbers, so a twin that reads
the wrong gain or re-derives one fails too.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from dsc_framework import RobotModel
from dsc_framework.control import Controller, make_controller
from dsc_framework.control.adaptive import SlotineLi
from dsc_framework.control.computed_torque import ComputedTorque
from dsc_framework.control.dynamic_surface import DynamicSurface
from dsc_framework.control.rbf_dsc import NeuralDynamicSurface
from dsc_framework.control.sliding_mode import SlidingMode
from dsc_framework.simulation.loop import _native_parameters
from dsc_framework.simulation.stepper import PlantParameters

TICKS = 20
TOL = 1e-12
DT = 1e-3

#: Two frames per robot for the expected load forces.
FRAMES = {
    "paper_robot": ("arm1_tip", "arm2_tip"),
    "spatial_arm": ("flange", "upper"),
    "floating_robot": ("flange", "upper"),
}


def _gains(kind: str, nv: int, rng: np.random.Generator) -> dict[str, Any]:
    """Per-joint random gains of each twin (within what the classes accept)."""
    g = lambda lo, hi: rng.uniform(lo, hi, nv)  # noqa: E731
    if kind in ("dsc", "dsc_exact"):
        return {"c1": g(20, 60), "c2": g(20, 60), "tau_f": g(0.004, 0.02), "discretization": kind[4:] or "euler"}
    if kind == "smc":
        return {"lam": g(5, 15), "k": g(10, 30), "phi": g(0.05, 0.5)}  # a boundary layer: sat is not a sign here
    if kind == "ctc":
        return {"kp": g(1000, 3000), "kd": g(50, 150)}
    if kind == "rbf_dsc":
        return {"gamma": g(100, 800), "sigma": g(0.0, 0.1), "nodes": 5, "span": 1.5, "width": 3.0, "c1": g(30, 50)}
    if kind == "adaptive":
        return {"lam": g(10, 30), "kd": g(50, 150), "gamma": 4.0}
    raise AssertionError(kind)


def _controller(kind: str, robot: RobotModel, rng: np.random.Generator) -> Controller:
    return make_controller("dsc" if kind == "dsc_exact" else kind, robot, DT, **_gains(kind, robot.nv, rng))


def close(x: Any, y: Any, tol: float = TOL) -> bool:
    a, b = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    scale = max(1.0, float(np.max(np.abs(a), initial=0.0)))
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= tol * scale))


def _twin(native_module, ctrl: Controller, frames: tuple[int, int]):
    law = ctrl.native_law()
    assert law is not None
    params = PlantParameters(
        damping=ctrl.model.damping.astype(float), grasp_frames=frames, grasp=None, actual_load=False
    )
    return law, native_module.TwinLaw(ctrl.model.model, params, law.kind, _native_parameters(law.parameters))


def _ticks(robot: RobotModel, rng: np.random.Generator):
    """Seeded random ticks near a moving reference; the load held at every other one."""
    q_ref = robot.random_configuration(rng)
    for i in range(TICKS):
        q_ref = robot.integrate(q_ref, rng.uniform(-0.05, 0.05, robot.nv))
        q = robot.integrate(q_ref, rng.uniform(-0.2, 0.2, robot.nv))
        v_ref, a_ref = rng.uniform(-1, 1, robot.nv), rng.uniform(-3, 3, robot.nv)
        v = v_ref + rng.uniform(-0.5, 0.5, robot.nv)
        hat = rng.normal(size=(2, 3)) * 5 if i % 2 else None
        yield q, v, q_ref, v_ref, a_ref, hat


def _items(frames: tuple[int, int], hat: np.ndarray | None) -> tuple:
    if hat is None:
        return ()
    return tuple((f, np.concatenate([hat[i], np.zeros(3)])) for i, f in enumerate(frames))


def _state(ctrl: Controller) -> dict[str, np.ndarray]:
    """The Python controller's state in the twin's names."""
    if isinstance(ctrl, SlotineLi):
        return {"theta_hat": ctrl.theta_hat, "load_scale": np.array([ctrl.load_scale]), "V": np.array([ctrl._V])}
    if isinstance(ctrl, DynamicSurface):
        out = {"x2d": np.zeros(0) if ctrl.x2d is None else ctrl.x2d, "V": np.array([ctrl._V])}
        if isinstance(ctrl, NeuralDynamicSurface):
            out["weights"] = ctrl.weights.ravel()
        return out
    return {}


@pytest.mark.parametrize("robot_name", list(FRAMES))
@pytest.mark.parametrize("kind", ["dsc", "dsc_exact", "smc", "ctc", "rbf_dsc", "adaptive"])
def test_law_twin(native_module, kind: str, robot_name: str, request: pytest.FixtureRequest) -> None:
    robot: RobotModel = request.getfixturevalue(robot_name)
    rng = np.random.default_rng(31)
    ctrl = _controller(kind, robot, rng)
    ctrl.reset()
    frames = tuple(robot.frame_id(f) for f in FRAMES[robot_name])
    law, twin = _twin(native_module, ctrl, frames)  # type: ignore[arg-type]
    assert twin.signal_size == sum(int(np.prod(s)) for s in law.signals.values())
    composes = type(ctrl).torque_unchecked is Controller.torque_unchecked
    moved = 0.0
    for q, v, q_ref, v_ref, a_ref, hat in _ticks(robot, rng):
        flat = np.zeros(0) if hat is None else hat
        if composes:
            assert close(twin.outer_law(q, v, q_ref, v_ref, a_ref), ctrl.outer_law(q, v, q_ref, v_ref, a_ref))
        expected = ctrl.torque_unchecked(q, v, q_ref, v_ref, a_ref, _items(frames, hat))  # type: ignore[arg-type]
        assert close(twin.torque(q, v, q_ref, v_ref, a_ref, flat), expected)
        before = {k: np.array(x, dtype=float) for k, x in _state(ctrl).items()}
        ctrl.advance(q, v, q_ref, v_ref, a_ref)
        twin.advance(q, v, q_ref, v_ref, a_ref, flat)
        V = ctrl.lyapunov()
        assert (np.isnan(V) and np.isnan(twin.lyapunov())) or close(twin.lyapunov(), V)
        state = twin.state()
        for name, x in _state(ctrl).items():
            assert close(state[name], x), name
            if before[name].size:
                moved = max(moved, float(np.abs(np.asarray(x) - before[name]).max()))
        signals = ctrl.signals()
        if signals:
            assert close(twin.signals(), np.concatenate([np.ravel(s) for s in signals.values()]))
    if kind in ("dsc", "dsc_exact", "rbf_dsc", "adaptive"):
        assert moved > 1e-6  # the state moved: its update was compared, not only its start


def test_twin_refuses_unknown_kinds_and_bad_sizes(native_module, paper_robot: RobotModel) -> None:
    params = PlantParameters(
        damping=paper_robot.damping.astype(float), grasp_frames=None, grasp=None, actual_load=False
    )
    with pytest.raises(ValueError, match="no compiled law of kind 'pid'"):
        native_module.TwinLaw(paper_robot.model, params, "pid", {})
    gains = _native_parameters({"kp": np.ones(3), "kd": np.ones(4)})
    with pytest.raises(ValueError, match="kp: expected 4 numbers, got 3"):
        native_module.TwinLaw(paper_robot.model, params, "ctc", gains)


class PlainSubclass(DynamicSurface):
    """Inherits the whole law: the twin is still its law."""


class OwnOuterLaw(DynamicSurface):
    """Replaces the outer law: its own law must run, not the built-in twin."""

    def outer_law(self, q, v, q_ref, v_ref, a_ref):
        return 0.5 * super().outer_law(q, v, q_ref, v_ref, a_ref)


class OwnAdvance(SlidingMode):
    def advance(self, q, v, q_ref, v_ref, a_ref) -> None:
        pass


class OwnSignals(ComputedTorque):
    def signals(self):
        return {"zero": np.zeros(1)}


class OwnBasis(NeuralDynamicSurface):
    def basis(self, S1, S2, q, v):
        return 2.0 * super().basis(S1, S2, q, v)


class OwnRegressor(SlotineLi):
    def regressor(self, q, v, v_r, a_r):
        return super().regressor(q, v, v_r, a_r)


def test_native_law_only_for_the_builtin_laws(paper_robot: RobotModel) -> None:
    for name in ("dsc", "smc", "ctc", "rbf_dsc", "adaptive"):
        law = make_controller(name, paper_robot, DT).native_law()
        assert law is not None and law.kind == name
    assert PlainSubclass(paper_robot, DT).native_law() is not None
    for cls in (OwnOuterLaw, OwnAdvance, OwnSignals, OwnBasis, OwnRegressor):
        assert cls(paper_robot, DT).native_law() is None, cls.__name__
    patched = make_controller("ctc", paper_robot, DT)
    patched.outer_law = lambda *args: np.zeros(4)  # type: ignore[method-assign]
    assert patched.native_law() is None  # replaced on the instance


def test_twin_takes_the_instances_gains(native_module, paper_robot: RobotModel) -> None:
    """Gains changed on the instance after construction are the ones the twin uses."""
    ctrl = make_controller("ctc", paper_robot, DT)
    ctrl.kp[:] = [1.0, 2.0, 3.0, 4.0]  # type: ignore[attr-defined]
    _, twin = _twin(native_module, ctrl, (0, 0))
    q = np.full(4, 0.1)
    z = np.zeros(4)
    assert close(twin.outer_law(q, z, z, z, z), -ctrl.kp * q)  # type: ignore[attr-defined]
