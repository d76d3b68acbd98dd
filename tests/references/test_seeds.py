"""Start configurations chosen from the model and the seeds tried when a
q_seed fails (references/seeds.py), and the conditioning along a path
(references/conditioning.py)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from dsc_framework.config import ReferenceSection, RobotSection, Scenario, SimulationSection, build_robot, prepare
from dsc_framework.config.prepare import SeedReplacedWarning
from dsc_framework.errors import ConfigError
from dsc_framework.model.robot import RobotModel
from dsc_framework.model.robots import has_example_robot_data, resolve_robot
from dsc_framework.references import seeds
from dsc_framework.references.conditioning import limit_margins, path_conditioning, task_conditioning, task_jacobian

needs_erd = pytest.mark.skipif(not has_example_robot_data(), reason="needs example-robot-data")


def erd(name: str) -> RobotModel:
    src = resolve_robot("example-robot-data:" + name)
    return RobotModel.from_urdf(src.text())


def test_task_conditioning_counts_the_tasks_directions(spatial_arm: RobotModel, planar_arm: RobotModel) -> None:
    # a planar arm's out-of-plane row does not make it singular; a stretched arm is
    from dsc_framework.references.conditioning import task_rank

    tool = planar_arm.frame_names[-1]
    rank = task_rank(planar_arm, [tool], [False])
    assert rank == 2
    bent = planar_arm.neutral() + np.array([0.3, 1.0])
    straight = planar_arm.neutral()
    J_bent = task_jacobian(planar_arm, bent, [tool], [False])
    J_straight = task_jacobian(planar_arm, straight, [tool], [False])
    assert task_conditioning(J_bent, rank) > 0.1
    assert task_conditioning(J_straight, rank) < 1e-9
    assert task_conditioning(J_bent, 3) == 0.0  # three directions: the plane's normal is never reached


@needs_erd
def test_the_start_configuration_is_the_best_conditioned_sample_inside_the_margin() -> None:
    model = erd("ur3")
    frames, oriented = ["tool0"], [True]
    ranked = seeds.ranked_starts(model, frames, oriented)
    assert len(ranked) == seeds.START_SAMPLES + 1  # no gravity refusal: the UR3 holds itself
    sigmas = [c.sigma for c in ranked]
    assert sigmas == sorted(sigmas, reverse=True)
    best = seeds.start_configuration(model, frames, oriented)
    assert np.array_equal(best.q, ranked[0].q) and best.sigma == ranked[0].sigma
    assert best.margin >= seeds.START_MARGIN - 1e-12  # every sample inside the limits less the margin
    assert all(m >= seeds.START_MARGIN - 1e-12 for m in limit_margins(model, best.q).values())
    again = seeds.start_configuration(model, frames, oriented)  # seeded: the same
    assert np.array_equal(again.q, best.q)
    other = seeds.start_configuration(model, frames, oriented, seed=1)
    assert not np.array_equal(other.q, best.q)


@needs_erd
def test_alternative_seeds_put_the_tool_where_the_seed_does() -> None:
    model = erd("ur3")
    q_seed = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2])
    target = model.frame_placement(q_seed, "tool0")
    found = seeds.alternative_seeds(model, ["tool0"], [True], q_seed)
    assert found  # a 6-DOF arm has other branches to the same pose
    for q in found:
        M = model.frame_placement(q, "tool0")
        assert np.allclose(M.translation, target.translation, atol=1e-9)
        assert np.allclose(M.rotation, target.rotation, atol=1e-8)
        assert np.max(np.abs(model.difference(q, q_seed))) > 1e-3
    near = seeds.nearby_seeds(model, ["tool0"], [True], q_seed, spread=0.5)
    assert len(near) == seeds.ALTERNATIVE_SEEDS
    assert all(np.max(np.abs(model.difference(q, q_seed))) <= 0.5 + 1e-9 for q in near)


def _talos(q_seed: tuple[float, ...]) -> Scenario:
    frame = "wrist_left_ft_tool_link"
    segment = {"kind": "line", "end": [0.05, 0.0, 0.0], "duration": 0.3}
    return Scenario(
        robot=RobotSection(urdf="example-robot-data:talos_left_arm", tool_frames=(frame,)),
        reference=ReferenceSection(
            kind="task",
            q_seed=q_seed,
            q_initial=(),
            settings={"frames": {frame: {"origin": "initial", "orientation": "hold", "segments": [segment]}}},
        ),
        simulation=SimulationSection(duration=0.4),
    )


@needs_erd
def test_a_singular_q_seed_is_replaced_and_said() -> None:
    # TALOS's arm stretched down (its neutral configuration clipped into the limits) is singular
    scn = _talos(())
    with pytest.warns(SeedReplacedWarning, match=r"q_seed failed the inverse kinematics .* is used: q_seed = \["):
        p = prepare(scn)
    used = np.array(p.scenario.reference.q_seed)
    assert used.shape == (7,) and np.allclose(p.reference.q[0], used)
    model = p.model
    rank_q = task_conditioning(task_jacobian(model, used, ["wrist_left_ft_tool_link"], [True]), 6)
    assert rank_q > 1e-3  # the one used is not singular


@needs_erd
def test_a_path_through_a_singularity_says_how_singular_it_became() -> None:
    # every seed fails when the path itself leaves the workspace: the error says how singular it became
    frame = "wrist_left_ft_tool_link"
    scn = _talos((0.5, 0.5, -1.0, 0.0, 0.0, 0.0, 0.0)).with_options(
        reference={
            "settings": {
                "frames": {
                    frame: {
                        "origin": "initial",
                        "orientation": "hold",
                        "segments": [{"kind": "line", "end": [3.0, 0.0, 0.0], "duration": 0.3}],
                    }
                }
            }
        }
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(
            ConfigError, match=r"smallest singular value \(reach-scaled\) is [0-9.e-]+ at the start"
        ) as e:
            prepare(scn)
    assert "other configurations" in str(e.value) and "check-reference" in str(e.value)


def test_path_conditioning_of_the_paper_reference() -> None:
    p = prepare(Scenario())
    frames = list(p.scenario.robot.tool_frames)
    pc = path_conditioning(p.model, frames, [False, False], p.reference.t, p.reference.q, count=11)
    assert pc.t.size == 11 and pc.t[0] == 0.0 and pc.t[-1] == p.reference.t[-1]
    assert np.all(pc.sigma > 0.1)  # the paper's arms stay bent
    s, ts = pc.worst_sigma()
    assert s == pc.sigma.min() and ts in pc.t
    assert "smallest joint-limit margin" in pc.summary()
    robot = build_robot(Scenario()).model
    assert robot.nv == 4
