"""The defaults derived from the model (config/defaults.py): the disturbance's
size and the gains follow the rules docs/defaults.md states, on several robots;
what a scenario gives is kept; the paper's scenario derives nothing."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from dsc_framework.config import ControllersSection, DisturbanceSection, Scenario, prepare, run
from dsc_framework.config import defaults as dd
from dsc_framework.config.sections import (
    PAPER_CONTROLLER_GAINS,
    MetricsSection,
    ReferenceSection,
    RobotSection,
    SimulationSection,
)
from dsc_framework.control import CONTROLLERS
from dsc_framework.model.robots import has_example_robot_data
from dsc_framework.physics.disturbance import MultiSine
from dsc_framework.simulation.numerics import FastJointWarning

needs_erd = pytest.mark.skipif(not has_example_robot_data(), reason="needs example-robot-data")

# A 5 cm circle held by the tool frame, nothing else given.
CIRCLE = {
    "frames": {
        "FRAME": {
            "origin": "initial",
            "segments": [{"kind": "circle", "center": [0.0, 0.0, 0.05], "axis": [1.0, 0.0, 0.0], "duration": 0.3}],
        }
    }
}


def generic(
    urdf: str, frame: str, q_seed: tuple[float, ...], axis: tuple[float, ...] = (1.0, 0.0, 0.0), **sections: object
) -> Scenario:
    """A task scenario with nothing but the robot, the frame, the seed and a short circle."""
    centre = [0.05 * (1 - abs(a)) if i == 2 or (i == 1 and axis[2]) else 0.0 for i, a in enumerate(axis)]
    segment = {**CIRCLE["frames"]["FRAME"]["segments"][0], "axis": list(axis), "center": centre}  # type: ignore[index]
    settings = {"frames": {frame: {"origin": "initial", "segments": [segment]}}}
    base = {
        "robot": RobotSection(urdf=urdf, tool_frames=(frame,)),
        "reference": ReferenceSection(kind="task", q_seed=q_seed, q_initial=(), settings=settings),
        "simulation": SimulationSection(duration=0.3),
        "disturbance": DisturbanceSection(),
        "controllers": ControllersSection(run=("dsc", "smc", "ctc", "adaptive", "rbf_dsc")),
        "metrics": MetricsSection(),
    }
    base.update(sections)
    return Scenario(**base)  # type: ignore[arg-type]


CASES = {
    "planar_3link": (
        "planar_dual_arm_3link",
        "arm1_tip",
        (0.3954, 1.9134, 0.8328, 3.0162, -1.4376, -1.5786),
        (0, 0, 1.0),
    ),
    "ur3": ("example-robot-data:ur3", "tool0", (0.0, -1.57, 1.57, -1.57, -1.57, 0.0)),
    "so101": ("example-robot-data:so101", "gripper_frame_link", (0.0, 0.5, 0.5, 0.5, 0.0, 0.0)),
}


def case(name: str) -> pytest.param:
    return pytest.param(name, marks=[needs_erd] if name != "planar_3link" else [])


@pytest.fixture(scope="module")
def prepared_cases() -> dict[str, object]:
    return {}


def _prepared(name: str, cache: dict[str, object]) -> object:
    if name not in cache:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cache[name] = prepare(generic(*CASES[name]))
    return cache[name]


def _bounds(prepared: object) -> tuple[np.ndarray, np.ndarray]:
    """(max |M^-1| over the reference's samples the rule uses, the disturbance's per-joint peak torque)."""
    from dsc_framework.config.prepare import _samples

    model = prepared.model  # type: ignore[attr-defined]
    inv = np.max([np.abs(model.minverse(q)) for q in _samples(prepared.reference)], axis=0)  # type: ignore[attr-defined]
    scale = np.broadcast_to(np.asarray(prepared.scenario.disturbance.options["scale"], dtype=float), (model.nv,))  # type: ignore[attr-defined]
    t = prepared.reference.t  # type: ignore[attr-defined]
    peak = np.max(np.abs(MultiSine(model.nv, scale).sample(t)), axis=0)
    return inv, peak


@pytest.mark.parametrize("name", [case(n) for n in CASES])
def test_the_derived_disturbance_bounds_the_joint_accelerations(name: str, prepared_cases: dict[str, object]) -> None:
    p = _prepared(name, prepared_cases)
    derived = p.derived  # type: ignore[attr-defined]
    assert "scale" in derived.disturbance and "scale" in p.scenario.disturbance.options  # type: ignore[attr-defined]
    inv, peak = _bounds(p)
    bound = inv @ peak
    A = dd.DISTURBANCE_ACCELERATION
    assert np.all(bound <= A * (1 + 1e-6))  # the rule's guarantee
    assert np.max(bound) > 0.9 * A  # and it is tight: the sizes grow until a joint meets it
    assert np.allclose(derived.acceleration_bound, bound, rtol=1e-9)
    eff = p.model.effort_limits  # type: ignore[attr-defined]
    capped = np.isfinite(eff) & (eff > 0)
    assert np.all(peak[capped] <= dd.DISTURBANCE_EFFORT_FRACTION * eff[capped] * (1 + 1e-9))
    # per joint: the light wrist gets far less torque than the shoulder
    assert np.max(peak) > 10 * np.min(peak[peak > 0])


@pytest.mark.parametrize("name", [case(n) for n in CASES])
def test_the_derived_gains_follow_the_rules(name: str, prepared_cases: dict[str, object]) -> None:
    p = _prepared(name, prepared_cases)
    scn, derived, model = p.scenario, p.derived, p.model  # type: ignore[attr-defined]
    dt = 1.0 / scn.simulation.control_rate
    assert scn.controllers.spec("dsc")[1] == {"c1": 50.0, "c2": 50.0, "tau_f": 0.005, "discretization": "euler"}
    assert scn.controllers.spec("ctc")[1] == {"kp": 2500.0, "kd": 100.0}
    smc = scn.controllers.spec("smc")[1]
    k = np.broadcast_to(np.asarray(smc["k"], dtype=float), (model.nv,))
    expected_k = np.maximum(dd.SMC_K_FLOOR, dd.SMC_K_MARGIN * derived.acceleration_bound)
    assert np.allclose(k, expected_k, rtol=5e-3)  # 3 significant digits
    phi = np.broadcast_to(np.asarray(smc["phi"], dtype=float), (model.nv,))
    assert np.allclose(phi, dd.SMC_LAYER * k * dt, rtol=5e-3)
    adaptive = scn.controllers.spec("adaptive")[1]
    from dsc_framework.config.prepare import _samples

    m_eff = 1.0 / np.max([np.diag(model.minverse(q)) for q in _samples(p.reference)], axis=0)  # type: ignore[attr-defined]
    assert np.allclose(np.asarray(adaptive["kd"], dtype=float), dd.ADAPTIVE_KD_RATE * m_eff, rtol=5e-3)
    assert adaptive["gamma"] == dd.ADAPTIVE_GAMMA and adaptive["lam"] == 20.0
    rbf = scn.controllers.spec("rbf_dsc")[1]
    assert rbf["c1"] == 50.0 and rbf["gamma"] == CONTROLLERS["rbf_dsc"].defaults["gamma"]
    # the runs use them: the SMC's built controller has the derived layer
    res = run(p, "smc", engine="python")  # type: ignore[arg-type]
    assert res.meta["gains"]["phi"] == smc["phi"]


def test_the_dsc_gains_follow_the_control_rate() -> None:
    inertia, bound = np.ones(2), np.zeros(2)
    slow = dd.derived_gains("dsc", {}, 1.0 / 200.0, inertia, bound)  # 200 Hz: 5 % of the rate is 10 /s
    assert slow["c1"] == slow["c2"] == pytest.approx(10.0) and slow["tau_f"] == pytest.approx(0.0125)
    assert dd.derived_gains("ctc", {}, 1.0 / 200.0, inertia, bound) == {"kp": pytest.approx(100.0), "kd": 20.0}
    # a given k is kept and the layer follows it
    assert dd.derived_gains("smc", {"k": 80.0}, 1e-3, inertia, bound)["phi"] == pytest.approx(0.16)
    assert dd.derived_gains("my_module:Mine", {}, 1e-3, inertia, bound) == {}


def test_what_a_scenario_gives_is_kept() -> None:
    scn = generic(
        *CASES["planar_3link"],
        disturbance=DisturbanceSection("multisine", {"scale": 0.5}),
        controllers=ControllersSection(run=("smc", "dsc"), settings={"smc": {"k": 30.0}, "dsc": {"c1": 80.0}}),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = prepare(scn)
    assert p.derived.disturbance == {}
    assert p.scenario.disturbance.options == {"scale": 0.5}
    assert p.scenario.controllers.spec("smc")[1]["k"] == 30.0
    assert p.scenario.controllers.spec("smc")[1]["phi"] == pytest.approx(2 * 30.0 * 1e-3)
    assert p.scenario.controllers.spec("dsc")[1]["c1"] == 80.0 and p.scenario.controllers.spec("dsc")[1]["c2"] == 50.0
    # the SMC's k also covers a given disturbance: twice its acceleration bound where that is above 50
    big = generic(*CASES["planar_3link"], disturbance=DisturbanceSection("multisine", {"scale": 200.0}))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        q = prepare(big)
    k = np.asarray(q.scenario.controllers.spec("smc")[1]["k"], dtype=float)
    assert np.max(k) > dd.SMC_K_FLOOR and np.allclose(k, np.maximum(50.0, 2 * q.derived.acceleration_bound), rtol=5e-3)


def test_the_paper_scenario_derives_nothing() -> None:
    scn = Scenario()
    p = prepare(scn)
    assert p.derived.empty and p.scenario is scn
    assert scn.disturbance.as_dict() == {"kind": "multisine", "scale": 1.0}
    for name, gains in PAPER_CONTROLLER_GAINS.items():
        assert scn.controllers.spec(name)[1] == gains
        # the paper's gains are the controllers' own defaults: its published runs do not move
        assert gains == {k: v for k, v in CONTROLLERS[name].defaults.items() if k in gains}
    assert set(PAPER_CONTROLLER_GAINS["rbf_dsc"]) == set(CONTROLLERS["rbf_dsc"].defaults) | {
        "c1",
        "c2",
        "tau_f",
        "discretization",
    }
    # a paper file that sets one gain keeps the paper's others
    from dsc_framework.config.loader import scenario_from_dict

    one = scenario_from_dict({"controllers": {"smc": {"phi": 0.05}}})
    assert one.controllers.spec("smc")[1] == {"lam": 10.0, "k": 20.0, "phi": 0.05}
    assert one.disturbance.as_dict() == {"kind": "multisine", "scale": 1.0}
    # a generic file derives them
    generic_file = scenario_from_dict({"reference": {"kind": "joint"}})
    assert generic_file.controllers.settings == {} and generic_file.disturbance.options == {}


FAST_URDF = """<?xml version="1.0"?>
<robot name="fast_wrist">
  <link name="base"/>
  <link name="upper"><inertial><mass value="2.0"/><origin xyz="0.25 0 0"/>
    <inertia ixx="0.01" iyy="0.05" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="wrist"><inertial><mass value="0.01"/><origin xyz="0 0 0"/>
    <inertia ixx="4e-6" iyy="4e-6" izz="4e-6" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="5"/><dynamics damping="0.1"/></joint>
  <joint name="roll" type="revolute"><parent link="upper"/><child link="wrist"/><origin xyz="0.5 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="5" velocity="5"/><dynamics damping="1.0"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="wrist"/><child link="tool"/><origin xyz="0.1 0 0"/></joint>
</robot>
"""


def test_a_joint_too_fast_for_the_control_rate_is_named_with_the_ways_out(tmp_path) -> None:  # type: ignore[no-untyped-def]
    urdf = tmp_path / "fast.urdf"
    urdf.write_text(FAST_URDF)
    scn = Scenario(
        robot=RobotSection(urdf=str(urdf), tool_frames=("tool",)),
        reference=ReferenceSection(
            kind="joint", q_seed=(), q_initial=(), settings={"amplitude": 0.1, "frequency": 1.0}
        ),
        simulation=SimulationSection(duration=0.05, substeps=1),
    )
    with pytest.warns(FastJointWarning, match=r"joint 'roll' is too fast for the control rate") as caught:
        p = prepare(scn)
    text = str(caught[0].message)
    fast = p.derived.fast_joints[0]
    assert fast.joint == "roll" and fast.retained < 0.2
    assert "armature = { roll = " in text and "Hz" in text and "locked" in text
    # the armature it suggests removes the warning
    fixed = scn.with_options(robot={"armature": {"roll": fast.armature_needed * 1.01}})
    with warnings.catch_warnings():
        warnings.simplefilter("error", FastJointWarning)
        q = prepare(fixed)
    assert q.derived.fast_joints == () and q.model.armature[1] == pytest.approx(fast.armature_needed * 1.01)


def test_the_lost_tracking_bound_of_a_tool_frame_follows_its_reach() -> None:
    """10 % of the longest tool chain's reach, unless given; the paper states its 0.24 m."""
    from dsc_framework.config.sections import PAPER_LOST_TIP_ERROR
    from dsc_framework.references import chain_reach

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = prepare(generic(*CASES["planar_3link"]))
    reach = chain_reach(p.model, "arm1_tip")[2]
    assert p.derived.metrics == {"lost_tip_error": pytest.approx(dd.LOST_TIP_REACH * reach, rel=1e-3)}
    assert p.scenario.metrics.lost_tip_error == p.derived.metrics["lost_tip_error"]
    assert any(line.startswith("lost track: a tool frame") for line in p.derived.lines())
    r = run(p, "ctc", engine="python")
    assert r.meta["tracking_bounds"]["tip_error_m"] == p.scenario.metrics.lost_tip_error
    given = prepare(generic(*CASES["planar_3link"], metrics=MetricsSection(lost_tip_error=0.01)))
    assert "lost_tip_error" not in given.derived.metrics and given.scenario.metrics.lost_tip_error == 0.01
    assert (
        Scenario().metrics.lost_tip_error
        == PAPER_LOST_TIP_ERROR
        == pytest.approx(dd.LOST_TIP_REACH * chain_reach(prepare(Scenario()).model, "arm1_tip")[2])
    )
