"""The compiled plant step (dsc_framework.simulation.native) against the Python loop.

Both engines solve the same equations (eq. 8 by ABA, the grasp of eq. 3-7
with the "actual" load relation in closed form, RK4 with the torque held), so
every recorded array must coincide to round-off: on the paper's scenario in
both load modes, with substeps, torque limits, model and load mismatch, on
robots with nq != nv, at divergence and at the unbounded-squeeze error. The
build itself fails with a message that names what is missing.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from dsc_framework import InputError, RobotModel, SimulationDiverged
from dsc_framework.config import LoadSection, PlantSection, ReferenceSection, Scenario, SimulationSection, prepare, run
from dsc_framework.control import make_controller
from dsc_framework.physics.disturbance import MultiSine
from dsc_framework.physics.grasp import FrictionGrasp
from dsc_framework.simulation import Plant, RunReference, native, simulate, tick_times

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


@pytest.fixture(scope="module")
def module():
    """The compiled module (built here on a fresh machine: about 20-60 s, once)."""
    return native.load()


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
            simulation=SimulationSection(duration=2.4, substeps=3),
            load=LoadSection(safety=1.2),
        )
    )
    assert_same(*both(p, "dsc"))


def test_torque_limit_and_model_mismatch_same(module) -> None:
    p = prepare(Scenario(simulation=SimulationSection(duration=2.3, torque_limit=300.0)))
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
            simulation=SimulationSection(duration=3.0),
            load=LoadSection(safety=1.6),
        )
    )
    messages = []
    for engine in ("python", "native"):
        with pytest.raises(InputError, match="no bounded squeeze force") as err:
            run(p, "dsc", engine=engine)
        messages.append(str(err.value))
    assert messages[0] == messages[1]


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
            on_divergence="return",
            engine=engine,
        )
        out.append(r)
        with pytest.raises(SimulationDiverged, match=r"diverged at t = 0\.00\d+ s"):
            simulate(Plant(paper_robot), ctrl, ref, np.zeros(4), np.zeros(4), max_velocity=100.0, engine=engine)
    assert out[0].t.size == out[1].t.size < t.size
    assert out[0].meta["message"] == out[1].meta["message"]
    np.testing.assert_allclose(out[0].q, out[1].q, rtol=1e-12, atol=1e-12)


def test_plant_step_checks_its_arrays(module, paper_robot: RobotModel) -> None:
    grasp = FrictionGrasp(("arm1_tip", "arm2_tip"), mass=1.0, mu=0.35)
    step = native.plant_step(Plant(paper_robot, grasp), module)
    n, nv = 3, 4
    good = {
        "rec_q": np.zeros((n, nv)),
        "rec_v": np.zeros((n, nv)),
        "W": np.zeros((n - 1, 3, nv)),
        "W_last": np.zeros(nv),
        "H": np.full(n - 1, 1e-3),
        "held": np.zeros(n),
        "ref": np.zeros(0),
        "tips": np.zeros((n, 1, 3)),
        "fids": [paper_robot.frame_id("arm1_tip")],
        "fc": np.zeros((n, 2, 3)),
        "use": np.zeros((n, 2)),
    }
    step.bind(*good.values(), 1, 1e8)
    assert step.tick(0, np.zeros(4)) == 0
    with pytest.raises(ValueError, match="u: expected 4 numbers, got 3"):
        step.tick(1, np.zeros(3))
    with pytest.raises(ValueError, match="tick index out of range"):
        step.tick(7, np.zeros(4))
    step.unbind()
    bad = dict(good, rec_v=np.zeros((n, nv), dtype=np.float32))
    with pytest.raises(ValueError, match="rec_v: expected float64 data"):
        step.bind(*bad.values(), 1, 1e8)
    bad = dict(good, W=np.zeros((n, 3, nv)))
    with pytest.raises(ValueError, match=r"W: expected 24 numbers, got 36"):
        step.bind(*bad.values(), 1, 1e8)
    bad = dict(good, fids=[10_000])
    with pytest.raises(ValueError, match="tip frame index out of range"):
        step.bind(*bad.values(), 1, 1e8)


def test_engine_names_and_default(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(InputError, match=r"unknown engine 'fast'; valid engines: \['auto', 'native', 'python'\]"):
        native.resolve_engine("fast")
    monkeypatch.setenv("DSC_FRAMEWORK_ENGINE", "Python")
    assert native.resolve_engine(None) == ("python", None)
    monkeypatch.setenv("DSC_FRAMEWORK_ENGINE", "turbo")
    with pytest.raises(InputError, match="DSC_FRAMEWORK_ENGINE='turbo' is not an engine"):
        native.resolve_engine(None)


@pytest.fixture
def fresh_native(monkeypatch: pytest.MonkeyPatch, tmp_path: Path):
    """The native module's state as on a machine where nothing was built yet."""
    monkeypatch.setenv("DSC_FRAMEWORK_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(native, "_loaded", None)
    monkeypatch.setattr(native, "_failure", None)
    monkeypatch.setattr(native, "_warned", False)
    return tmp_path


def test_no_compiler_falls_back_with_one_warning(fresh_native, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CXX", "no-such-compiler-xyz")
    with pytest.raises(native.NativeUnavailable, match="no C\\+\\+ compiler: 'no-such-compiler-xyz' is not on PATH"):
        native.resolve_engine("native")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert native.resolve_engine("auto") == ("python", None)
        assert native.resolve_engine("auto") == ("python", None)
    assert [type(w.message) for w in caught] == [native.NativeUnavailableWarning]
    assert "no C++ compiler" in str(caught[0].message)
    p = prepare(Scenario(simulation=SimulationSection(duration=0.05)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", native.NativeUnavailableWarning)
        assert run(p, "dsc").meta["engine"] == "python"


def test_compile_error_is_reported_with_its_log(fresh_native, monkeypatch: pytest.MonkeyPatch) -> None:
    broken = fresh_native / "plant_step.cpp"
    broken.write_text("#error this source is broken on purpose\n")
    monkeypatch.setattr(native, "SOURCE", broken)
    with pytest.raises(
        native.NativeUnavailable, match=r"(?s)compiling plant_step.cpp failed .*broken on purpose"
    ) as err:
        native.build(verbose=False)
    log = Path(str(err.value).split("full log: ")[1].split(")")[0])
    assert log.is_file() and "broken on purpose" in log.read_text()
    assert not native.module_path().exists()  # nothing half-written is left as the module
    assert [p.name for p in native.module_path().parent.iterdir() if p.suffix == ".so"] == []


def test_cache_key_follows_the_source(fresh_native, monkeypatch: pytest.MonkeyPatch) -> None:
    first = native.module_path()
    assert first.parent.parent == fresh_native / "cache" / "native"
    other = fresh_native / "other.cpp"
    other.write_text(native.SOURCE.read_text() + "\n// changed\n")
    monkeypatch.setattr(native, "SOURCE", other)
    assert native.module_path() != first


def test_controller_side_unchanged_by_engine(module) -> None:
    """The engines differ only in the plant: the controller sees the same states."""
    p = prepare(Scenario(simulation=SimulationSection(duration=0.2)))
    ctrl = make_controller("dsc", p.model, 1e-3)
    a = simulate(Plant(p.model, p.grasp), ctrl, p.reference, p.q0, p.v0, engine="python")
    b = simulate(Plant(p.model, p.grasp), ctrl, p.reference, p.q0, p.v0, engine="native")
    assert_same(a, b)
