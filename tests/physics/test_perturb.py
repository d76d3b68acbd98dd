"""Perturbed robot models and loads (dsc_framework.physics.perturb), model mismatch in
runs, and property-based checks of the grasp and the model identities.

Measured (DSC, paper scenario, 0.5 s, no disturbance; every link +20 % mass,
inertia following): RMS joint error 1.91 -> 3.23 mrad, max tip error
2.70 -> 4.55 mm, peak torque 456.6 -> 463.6 N m. The controller's model
underestimates M, so it lags in the approach phase's large accelerations and
its feedback then commands more torque.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from urdfs import PLANAR_2LINK_URDF, SPATIAL_3DOF_URDF

from dsc_framework import InputError, ModelError, NameNotFound, RobotModel, URDFNotFound, urdf_path
from dsc_framework.config import (
    ControllersSection,
    DisturbanceSection,
    PlantSection,
    Scenario,
    SimulationSection,
    prepare,
    run,
)
from dsc_framework.control import make_controller
from dsc_framework.physics.disturbance import make_disturbance
from dsc_framework.physics.grasp import FrictionGrasp
from dsc_framework.physics.perturb import (
    Perturbation,
    RandomPerturbation,
    combine,
    inertial_links,
    moving_joints,
    perturb_load,
    perturb_urdf,
    perturbed_model,
)
from dsc_framework.results import metrics as mt
from dsc_framework.simulation.loop import Plant, simulate

PAPER_TEXT = urdf_path().read_text(encoding="utf-8")
PAPER = RobotModel.from_urdf(PAPER_TEXT)
LINKS = ["arm1_link1", "arm1_link2", "arm2_link1", "arm2_link2"]
JOINTS = ["arm1_joint1", "arm1_joint2", "arm2_joint1", "arm2_joint2"]


def _same_dynamics(a: RobotModel, b: RobotModel) -> bool:
    ma, mb = a.model, b.model
    return (
        ma.njoints == mb.njoints
        and all(
            np.array_equal(ma.inertias[i].toDynamicParameters(), mb.inertias[i].toDynamicParameters())
            and np.array_equal(ma.jointPlacements[i].homogeneous, mb.jointPlacements[i].homogeneous)
            for i in range(ma.njoints)
        )
        and all(
            np.array_equal(fa.placement.homogeneous, fb.placement.homogeneous)
            for fa, fb in zip(ma.frames, mb.frames, strict=True)
        )
        and np.array_equal(ma.damping, mb.damping)
        and np.array_equal(ma.lowerPositionLimit, mb.lowerPositionLimit)
        and np.array_equal(ma.effortLimit, mb.effortLimit)
    )


def _body_inertia(model: RobotModel, joint: str) -> pin.Inertia:
    return model.model.inertias[model.model.getJointId(joint)]


# ---------------------------------------------------------------------- names and factors
def test_names_are_read_from_the_urdf() -> None:
    assert inertial_links(PAPER_TEXT) == LINKS
    assert moving_joints(urdf_path()) == JOINTS  # a path works as well as the text
    assert inertial_links(SPATIAL_3DOF_URDF) == ["base", "turret", "upper", "fore"]


@pytest.mark.parametrize(
    ("perturbation", "kind", "bad"),
    [
        (Perturbation(link_mass_factor={"arm3_link1": 1.1}), "link", "arm3_link1"),
        (Perturbation(link_com_factor={"world": 1.1}), "link", "world"),  # no mass: nothing to scale
        (Perturbation(link_inertia_factor={"arm1_tip": 1.1}), "link", "arm1_tip"),
        (Perturbation(joint_damping_factor={"arm1_tip_joint": 1.1}), "joint", "arm1_tip_joint"),  # fixed joint
        (Perturbation(joint_damping_factor={"arm1_link1": 1.1}), "joint", "arm1_link1"),
    ],
)
def test_unknown_names_list_the_valid_ones(perturbation: Perturbation, kind: str, bad: str) -> None:
    with pytest.raises(NameNotFound, match=rf"unknown {kind} '{bad}'; valid {kind}s: '\*', ") as err:
        perturb_urdf(PAPER_TEXT, perturbation)
    assert err.value.valid == ["*", *(JOINTS if kind == "joint" else LINKS)]


@pytest.mark.parametrize("value", [0.0, -1.2, math.nan, math.inf, True, "1.2", None])
def test_factors_must_be_finite_and_positive(value: object) -> None:
    with pytest.raises(InputError, match="mass factor of 'arm1_link1' must be"):
        Perturbation(link_mass_factor={"arm1_link1": value})  # type: ignore[dict-item]


def test_bad_tables_and_spreads_are_rejected() -> None:
    with pytest.raises(InputError, match="mapping name -> factor"):
        Perturbation(link_mass_factor=[1.2])  # type: ignore[arg-type]
    with pytest.raises(InputError, match="keyed by name"):
        Perturbation(joint_damping_factor={3: 1.2})  # type: ignore[dict-item]
    for spread in (1.0, -0.1, math.nan, "0.2"):
        with pytest.raises(InputError, match="random mass spread must be"):
            RandomPerturbation(mass=spread)  # type: ignore[arg-type]
    with pytest.raises(URDFNotFound):
        inertial_links("/no/such/robot.urdf")
    with pytest.raises(ModelError, match=r"<mass value='heavy'> is not 1 number"):
        perturb_urdf(
            '<robot name="x"><link name="a"><inertial><mass value="heavy"/></inertial></link></robot>', Perturbation()
        )


# ---------------------------------------------------------------------- the description's reading
def _yourdfpy_description(text: str) -> dict[str, object]:
    """What yourdfpy reads of a URDF: the independent reading _describe is checked against."""
    import io

    import yourdfpy

    urdf = yourdfpy.URDF.load(io.BytesIO(text.encode("utf-8")), build_scene_graph=False, load_meshes=False)
    out: dict[str, object] = {}
    for link in urdf.robot.links:
        i = link.inertial
        if i is None or i.mass is None:
            continue
        origin = np.eye(4) if i.origin is None else np.asarray(i.origin, dtype=float)
        tensor = np.zeros((3, 3)) if i.inertia is None else np.asarray(i.inertia, dtype=float)
        out[link.name] = (float(i.mass), origin[:3, 3], origin[:3, :3], tensor)
    for joint in urdf.robot.joints:
        if joint.type != "fixed":
            dyn = joint.dynamics
            out["joint " + joint.name] = float(dyn.damping) if dyn is not None and dyn.damping is not None else 0.0
    return out


def _description_texts() -> list[tuple[str, str]]:
    from dsc_framework.model.description import shipped_urdfs
    from dsc_framework.model.robots import example_robot_data_robots, resolve_robot

    texts = [(name, path.read_text(encoding="utf-8")) for name, path in shipped_urdfs().items()]
    texts += [("planar_2link", PLANAR_2LINK_URDF), ("spatial_3dof", SPATIAL_3DOF_URDF)]
    texts.append(  # absent attributes: yourdfpy's defaults (mass 0, diagonal moments 1, rpy 0, damping 0)
        (
            "defaults",
            '<robot name="d"><link name="a"><inertial><mass/><inertia ixy="0.1"/><origin xyz="1 2 3"/>'
            '</inertial></link><link name="b"><inertial><mass value="2"/><origin rpy="0.3 -1.2 2.5"/></inertial>'
            '</link><link name="c"><inertial/></link><joint name="j" type="revolute"><parent link="a"/>'
            '<child link="b"/><dynamics friction="1"/></joint><joint name="k" type="continuous"><parent link="b"/>'
            '<child link="c"/><dynamics damping="0.25"/></joint></robot>',
        )
    )
    for name in example_robot_data_robots():
        texts.append((name, resolve_robot(f"example-robot-data:{name}").path.read_text(encoding="utf-8")))
    return texts


def test_the_description_reads_what_yourdfpy_reads() -> None:
    """_describe (lxml) against yourdfpy on every URDF at hand: the shipped ones,
    the tests' arms, one of absent attributes and, when installed, every robot
    of example-robot-data. Rotations agree to round-off, the rest exactly."""
    from dsc_framework.physics.perturb import _describe

    texts = _description_texts()
    for name, text in texts:
        d, ref = _describe(text), _yourdfpy_description(text)
        assert set(d.links) | {"joint " + j for j in d.joints} == set(ref), name
        for link in d.links:
            m, com, rot, tensor = ref[link]  # type: ignore[misc]
            assert d.mass[link] == m, (name, link)
            assert np.array_equal(d.com[link], com), (name, link)
            np.testing.assert_allclose(d.rotation[link], rot, rtol=0, atol=1e-15, err_msg=f"{name} {link}")
            assert np.array_equal(d.inertia[link], tensor), (name, link)
        for joint in d.joints:
            assert d.damping[joint] == ref["joint " + joint], (name, joint)


# ---------------------------------------------------------------------- exactness of 0 %
@pytest.mark.parametrize("text", [PAPER_TEXT, PLANAR_2LINK_URDF, SPATIAL_3DOF_URDF])
def test_unit_factors_reproduce_the_nominal_model_exactly(text: str) -> None:
    ones = Perturbation(
        link_mass_factor={"*": 1.0},
        link_com_factor={"*": 1.0},
        link_inertia_factor={"*": 1.0},
        joint_damping_factor={"*": 1.0},
    )
    assert ones.is_identity()
    assert _same_dynamics(RobotModel.from_urdf(text), perturbed_model(text, ones))
    zero = RandomPerturbation().sample(text, seed=7)
    assert zero.is_identity()
    assert _same_dynamics(RobotModel.from_urdf(text), perturbed_model(text, zero))


def test_only_the_perturbed_quantities_change() -> None:
    """The spatial arm's origins have rpy that yourdfpy's own writer would not
    reproduce to the last bit; the copy keeps them, so joint placements are exact."""
    nominal = RobotModel.from_urdf(SPATIAL_3DOF_URDF)
    pert = perturbed_model(SPATIAL_3DOF_URDF, Perturbation(link_mass_factor={"upper": 1.3}))
    for i in range(nominal.model.njoints):
        assert np.array_equal(nominal.model.jointPlacements[i].homogeneous, pert.model.jointPlacements[i].homogeneous)
    assert not np.array_equal(
        _body_inertia(nominal, "pitch").toDynamicParameters(), _body_inertia(pert, "pitch").toDynamicParameters()
    )
    for joint in ("yaw", "roll"):
        assert np.array_equal(
            _body_inertia(nominal, joint).toDynamicParameters(), _body_inertia(pert, joint).toDynamicParameters()
        )


# ---------------------------------------------------------------------- what each factor does
def test_each_factor_scales_its_quantity() -> None:
    """Spatial arm: inertial frames with rotations and offsets."""
    nominal = RobotModel.from_urdf(SPATIAL_3DOF_URDF)
    p = Perturbation(
        link_mass_factor={"fore": 1.25},
        link_com_factor={"fore": 0.8, "upper": 1.1},
        link_inertia_factor={"turret": 1.5},
        joint_damping_factor={"pitch": 0.5, "yaw": 2.0},
    )
    pert = perturbed_model(SPATIAL_3DOF_URDF, p)
    n_fore, p_fore = _body_inertia(nominal, "roll"), _body_inertia(pert, "roll")
    assert p_fore.mass == pytest.approx(1.25 * n_fore.mass, rel=1e-15)
    assert np.allclose(p_fore.lever, 0.8 * n_fore.lever, rtol=1e-14, atol=0)
    assert np.allclose(p_fore.inertia, 1.25 * n_fore.inertia, rtol=1e-13, atol=1e-18)  # follows the mass
    n_up, p_up = _body_inertia(nominal, "pitch"), _body_inertia(pert, "pitch")
    assert p_up.mass == n_up.mass and np.allclose(p_up.lever, 1.1 * n_up.lever, rtol=1e-14, atol=0)
    assert np.allclose(p_up.inertia, n_up.inertia, rtol=1e-14, atol=0)
    n_t, p_t = _body_inertia(nominal, "yaw"), _body_inertia(pert, "yaw")
    assert p_t.mass == n_t.mass and np.allclose(p_t.inertia, 1.5 * n_t.inertia, rtol=1e-13, atol=1e-18)
    assert np.allclose(pert.damping, nominal.damping * [2.0, 0.5, 1.0])  # roll has no <dynamics>: b = 0 stays 0


def test_star_sets_every_name_and_named_entries_override() -> None:
    p = Perturbation(link_mass_factor={"*": 1.2, "arm1_link2": 0.9}, inertia_follows_mass=False).resolve(PAPER_TEXT)
    assert p.link_mass_factor == {"arm1_link1": 1.2, "arm1_link2": 0.9, "arm2_link1": 1.2, "arm2_link2": 1.2}
    model = perturbed_model(PAPER_TEXT, p)
    assert model.link_masses() == pytest.approx({j: 1.5 * f for j, f in zip(JOINTS, [1.2, 0.9, 1.2, 1.2], strict=True)})
    for j in JOINTS:  # inertia_follows_mass=False: the tensor stays Table 1's
        assert _body_inertia(model, j).inertia[2, 2] == pytest.approx(0.18, rel=1e-15)


def test_combine_multiplies_factors_name_by_name() -> None:
    a = Perturbation(link_mass_factor={"*": 1.2}, joint_damping_factor={"arm1_joint1": 0.5})
    b = Perturbation(link_mass_factor={"arm1_link1": 0.5}, joint_damping_factor={"*": 2.0})
    c = combine(PAPER_TEXT, a, b)
    assert c.link_mass_factor == pytest.approx(
        {"arm1_link1": 0.6, "arm1_link2": 1.2, "arm2_link1": 1.2, "arm2_link2": 1.2}
    )
    assert c.joint_damping_factor == {
        "arm1_joint2": 2.0,
        "arm2_joint1": 2.0,
        "arm2_joint2": 2.0,
    }  # 0.5 * 2 = 1 is left out
    with pytest.raises(InputError, match="disagree"):
        combine(PAPER_TEXT, a, Perturbation(inertia_follows_mass=False))


def test_random_factors_are_seeded_and_within_the_spread() -> None:
    spec = RandomPerturbation(mass=0.2, damping=0.1)
    a, b, c = spec.sample(PAPER_TEXT, 1), spec.sample(PAPER_TEXT, 1), spec.sample(PAPER_TEXT, 2)
    assert a == b and a != c
    assert set(a.link_mass_factor) == set(LINKS) and set(a.joint_damping_factor) == set(JOINTS)
    assert not a.link_com_factor and not a.link_inertia_factor
    assert all(0.8 <= f <= 1.2 for f in a.link_mass_factor.values())
    assert all(0.9 <= f <= 1.1 for f in a.joint_damping_factor.values())
    many = np.array([list(spec.sample(PAPER_TEXT, s).link_mass_factor.values()) for s in range(200)])
    assert many.min() >= 0.8 and many.max() <= 1.2 and abs(many.mean() - 1.0) < 0.02


def test_perturb_load_scales_mass_and_mu_only() -> None:
    g = FrictionGrasp(("arm1_tip", "arm2_tip"), mass=1.0, mu=0.35, safety=1.2, size=(0.25, 0.1, 0.1))
    h = perturb_load(g, mass_factor=1.2, mu_factor=0.9)
    assert h.mass == pytest.approx(1.2) and h.mu == pytest.approx(0.315)
    assert h.frames == g.frames and h.safety == g.safety and h.size == g.size
    assert np.array_equal(h.normal, g.normal) and np.array_equal(h.gravity, g.gravity)
    assert g.mass == 1.0 and g.mu == 0.35  # the original is untouched
    same = perturb_load(g)
    assert same is not g and (same.mass, same.mu) == (g.mass, g.mu)
    with pytest.raises(InputError, match="load mu factor"):
        perturb_load(g, mu_factor=0.0)


# ---------------------------------------------------------------------- inertia validity (property)
@settings(max_examples=40, deadline=None)
@given(
    mass=st.floats(0.2, 5.0),
    inertia=st.floats(0.2, 5.0),
    com=st.floats(0.2, 5.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_perturbed_inertias_stay_physically_valid(mass: float, inertia: float, com: float, seed: int) -> None:
    p = combine(
        SPATIAL_3DOF_URDF,
        Perturbation(link_mass_factor={"*": mass}, link_inertia_factor={"*": inertia}, link_com_factor={"*": com}),
        RandomPerturbation(mass=0.5, inertia=0.5, com=0.5).sample(SPATIAL_3DOF_URDF, seed),
    )
    model = perturbed_model(SPATIAL_3DOF_URDF, p)
    for i in range(1, model.model.njoints):
        I = model.model.inertias[i]
        # About the body's centre of mass: symmetric positive definite, triangle inequality.
        moments = np.linalg.eigvalsh(I.inertia)
        assert I.mass > 0 and moments[0] > 0
        assert moments[0] + moments[1] >= moments[2] * (1 - 1e-9)
    q = model.random_configuration(np.random.default_rng(seed))
    assert np.all(np.linalg.eigvalsh(model.mass_matrix(q)) > 0)


# ---------------------------------------------------------------------- model mismatch in a run
@pytest.fixture(scope="module")
def short_paper() -> object:
    return prepare(
        Scenario(
            simulation=SimulationSection(duration=0.5),
            disturbance=DisturbanceSection("none", {}),
            controllers=ControllersSection(run=("dsc",)),
        )
    )


def test_zero_perturbation_reproduces_the_nominal_run_exactly(short_paper) -> None:
    nominal = run(short_paper, "dsc")
    zero = Perturbation(
        link_mass_factor={"*": 1.0},
        link_com_factor={"*": 1.0},
        link_inertia_factor={"*": 1.0},
        joint_damping_factor={"*": 1.0},
    )
    model = perturbed_model(short_paper.urdf_text, zero)
    same = simulate(
        Plant(model, perturb_load(short_paper.grasp, 1.0, 1.0), make_disturbance("none", model.nv)),
        make_controller("dsc", short_paper.model, 1e-3),
        short_paper.reference,
        short_paper.q0,
        short_paper.v0,
        tool_frames=list(short_paper.scenario.robot.tool_frames),
    )
    assert np.array_equal(nominal.q, same.q) and np.array_equal(nominal.tau, same.tau)
    assert np.array_equal(nominal.v, same.v)


@pytest.mark.parametrize("controller", ["dsc", "ctc"])
def test_heavier_links_in_the_plant_degrade_a_nominal_model_controller(short_paper, controller: str) -> None:
    nominal = run(short_paper, controller)
    heavy = run(short_paper, controller, plant=PlantSection(link_mass_factor=1.2))
    assert nominal.meta["success"] and heavy.meta["success"]
    # Larger tracking error (RMS joint error and max tip error) ...
    assert mt.rms_joint_error(heavy).max() > 1.3 * mt.rms_joint_error(nominal).max()
    assert mt.max_tip_error(heavy) > 1.3 * mt.max_tip_error(nominal)
    # ... and the feedback commands more torque, reaching a higher peak.
    assert mt.peak_torque(heavy).max() > mt.peak_torque(nominal).max()
    assert not np.array_equal(heavy.tau, nominal.tau)


def test_a_lighter_plant_load_changes_only_the_plant(short_paper) -> None:
    scn = short_paper.scenario.with_options(simulation={"duration": 2.3})  # past the grasp at 2 s
    prepared = prepare(scn)
    nominal = run(prepared, "dsc")
    light = run(prepared, "dsc", plant=PlantSection(load_mass_factor=0.8))
    held = nominal.grasp_active
    assert held.any()
    assert np.array_equal(nominal.q[~held], light.q[~held])  # before the grasp: identical
    assert not np.array_equal(nominal.q[held], light.q[held])
    assert light.meta["load"]["mass"] == pytest.approx(0.8)


# ---------------------------------------------------------------------- property-based: the grasp
unit = st.floats(-1.0, 1.0)
vec = st.tuples(st.floats(-30, 30), st.floats(-30, 30), st.floats(-30, 30))


@settings(max_examples=150, deadline=None)
@given(
    a=vec,
    normal=st.tuples(unit, unit, unit).filter(lambda n: np.linalg.norm(n) > 0.1),
    gravity=st.tuples(st.floats(-12, 12), st.floats(-12, 12), st.floats(-12, 12)),
    mu=st.floats(0.05, 2.0),
    mass=st.floats(0.01, 50.0),
    safety=st.floats(1.0, 3.0),
)
def test_grasp_forces_balance_and_stay_inside_the_cone(a, normal, gravity, mu, mass, safety) -> None:
    g = FrictionGrasp(("c1", "c2"), mass=mass, mu=mu, normal=np.array(normal), gravity=np.array(gravity), safety=safety)
    c = g.forces(np.array(a))
    f = mass * (np.array(a) - np.array(gravity))  # eq. 3: what the arms supply to the load
    scale = max(1.0, float(np.linalg.norm(f)))
    # The load feels the opposite of what it applies to the tips.
    assert np.allclose(-(c.on_tips[0] + c.on_tips[1]), f, atol=1e-9 * scale)
    assert np.all(c.normal >= 0)
    n = g.normal
    assert c.normal[1] - c.normal[0] == pytest.approx(float(n @ f), abs=1e-9 * scale)
    # Each contact's tangential share |f_t| / 2 is inside its cone, with the safety margin.
    for i, sign in ((0, 1.0), (1, -1.0)):
        t = -c.on_tips[i] + sign * c.normal[i] * n  # the tangential force on the load from tip i
        assert float(n @ t) == pytest.approx(0.0, abs=1e-9 * scale)
        assert np.linalg.norm(t) <= mu * c.normal[i] / safety + 1e-9 * scale
    assert np.all(c.friction_use <= 1.0 / safety + 1e-9)


# ---------------------------------------------------------------------- property-based: the model
LOWER, UPPER = PAPER.lower_limits, PAPER.upper_limits
q_st = st.tuples(*(st.floats(float(lo), float(hi)) for lo, hi in zip(LOWER, UPPER, strict=True))).map(np.array)
v_st = st.tuples(*(st.floats(-5, 5) for _ in range(4))).map(np.array)
a_st = st.tuples(*(st.floats(-50, 50) for _ in range(4))).map(np.array)
w_st = st.tuples(st.floats(-100, 100), st.floats(-100, 100), st.floats(-100, 100)).map(np.array)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(q=q_st)
def test_mass_matrix_is_symmetric_positive_definite(q: np.ndarray) -> None:
    M = PAPER.mass_matrix(q)
    assert np.array_equal(M, M.T)
    assert np.linalg.eigvalsh(M)[0] > 0


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(q=q_st, v=v_st, a=a_st, w1=w_st, w2=w_st)
def test_inverse_and_forward_dynamics_round_trip_with_wrenches(q, v, a, w1, w2) -> None:
    wrenches = {"arm1_tip": w1, "arm2_tip": w2}
    tau = PAPER.inverse_dynamics(q, v, a, wrenches)
    back = PAPER.forward_dynamics(q, v, tau, wrenches)
    assert np.allclose(back, a, rtol=1e-8, atol=1e-8 * (1 + np.abs(a).max()))
    # M a + C v + B v - sum J^T w = tau (eq. 8 with W = 0), from the separate terms.
    JT = sum(PAPER.frame_jacobian(q, f)[:3].T @ w for f, w in wrenches.items())
    rhs = PAPER.mass_matrix(q) @ a + PAPER.nle(q, v) + PAPER.friction_torque(v) - JT
    assert np.allclose(tau, rhs, rtol=1e-9, atol=1e-8 * (1 + np.abs(tau).max()))


# ---------------------------------------------------------------------- the model without a URDF round trip
def _flange_with_mass(text: str) -> str:
    """The spatial arm with a mass on its flange: a link merged into its parent
    joint's body through a fixed joint, with a rotated inertial frame."""
    inertial = (
        '<inertial><origin xyz="0.01 0.02 0.03" rpy="0.3 -0.2 0.5"/><mass value="0.4"/>'
        '<inertia ixx="0.002" ixy="0.0001" ixz="0" iyy="0.003" iyz="0.0002" izz="0.004"/></inertial>'
    )
    return text.replace('<link name="flange"/>', f'<link name="flange">{inertial}</link>')


def _robots_to_perturb() -> list[str]:
    texts = [PAPER_TEXT, PLANAR_2LINK_URDF, SPATIAL_3DOF_URDF, _flange_with_mass(SPATIAL_3DOF_URDF)]
    assert texts[-1] != SPATIAL_3DOF_URDF
    try:
        from dsc_framework.model.robots import resolve_robot

        texts.append(resolve_robot("example-robot-data:panda").text())  # fixed joints, hand links merged
    except Exception:  # noqa: BLE001 - the optional package is not installed
        pass
    return texts


@pytest.mark.parametrize("index", range(5))
def test_the_model_is_the_perturbed_urdfs_to_round_off(index: int) -> None:
    """perturbed_model changes the nominal model's inertias and damping directly;
    its dynamics are the model of the perturbed URDF text's (M, the bias forces
    and gravity at random states, the damping)."""
    texts = _robots_to_perturb()
    if index >= len(texts):
        pytest.skip("example-robot-data is not installed")
    text = texts[index]
    rng = np.random.default_rng(index)
    for seed in range(3):
        pert = RandomPerturbation(mass=0.3, com=0.3, inertia=0.3, damping=0.5).sample(text, seed=seed)
        direct = perturbed_model(text, pert, gravity=[0.0, -1.0, -9.0])
        parsed = RobotModel.from_urdf(perturb_urdf(text, pert), gravity=[0.0, -1.0, -9.0])
        assert np.array_equal(direct.damping, parsed.damping)
        for _ in range(5):
            q = parsed.random_configuration(rng)
            v = rng.normal(size=parsed.nv)
            M_d, M_p = direct.mass_matrix(q), parsed.mass_matrix(q)
            assert np.allclose(M_d, M_p, rtol=0, atol=1e-12 * np.abs(M_p).max())
            b_d, b_p = (
                direct.inverse_dynamics(q, v, np.zeros(parsed.nv)),
                parsed.inverse_dynamics(q, v, np.zeros(parsed.nv)),
            )
            assert np.allclose(b_d, b_p, rtol=0, atol=1e-11 * max(1.0, np.abs(b_p).max()))
    nominal = RobotModel.from_urdf(text)
    assert not np.allclose(direct.mass_matrix(q), nominal.mass_matrix(q))  # it did perturb


def test_the_model_without_a_round_trip_does_not_change_the_nominal() -> None:
    text = _flange_with_mass(SPATIAL_3DOF_URDF)
    first = perturbed_model(text, Perturbation(link_mass_factor={"flange": 2.0}))
    again = perturbed_model(text, Perturbation())
    assert _same_dynamics(RobotModel.from_urdf(text), again)
    assert first.link_masses() != again.link_masses()
