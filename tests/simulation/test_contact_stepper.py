"""The contact plant inside the sampled-data loop (plant load "contact")."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from dsc_framework.config import Scenario, prepare, run
from dsc_framework.control import make_controller
from dsc_framework.errors import LoadEventWarning
from dsc_framework.results import metrics as mt
from dsc_framework.simulation.loop import simulate
from dsc_framework.simulation.python_plant import Plant


def contact_run(safety: float, duration: float = 2.25):
    scn = Scenario().with_options(simulation={"duration": duration}, disturbance={"kind": "none", "options": {}})
    p = prepare(scn)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        grasp = dataclasses.replace(p.grasp, safety=safety)
        plant = Plant(p.model, grasp, None, "contact")
        ctrl = make_controller("dsc", p.model, 1.0 / scn.simulation.control_rate)
        r = simulate(
            plant, ctrl, p.reference, p.q0, p.v0, tool_frames=list(scn.robot.tool_frames), expected_grasp=grasp
        )
    return r, [w.message for w in caught if isinstance(w.message, LoadEventWarning)]


@pytest.fixture(scope="module")
def held():
    """Twice the squeeze the friction cone needs, held from the grasp start (2 s) for 2 s."""
    return contact_run(2.0, duration=4.0)


@pytest.mark.slow
def test_a_well_squeezed_load_is_carried_by_the_contacts(held) -> None:
    r, events = held
    assert r.success and not [e for e in events if e.event == "drop"]
    k = np.flatnonzero(r.grasp_active)[0] + 50
    width = np.linalg.norm(r.tip_positions[k:, 0] - r.tip_positions[k:, 1], axis=1)
    assert np.all(np.abs(width - 0.25) < 2e-4)  # the box's width, within 0.2 mm
    centre = r.tip_positions[k:].mean(axis=1)
    assert np.max(np.linalg.norm(r.load_position[k:] - centre, axis=1)) < 1e-3  # the box moves with the tips
    # The tips stay put on the box (measured: 0.08 um over the 2 s).
    assert mt.max_load_slip(r) < 1e-6
    assert (r.signals["contact_state"][k:] == 0).all()  # both stick throughout
    assert mt.load_dropped(r) is None
    assert mt.max_contact_violation(r) < 1e-4
    s = mt.summary_record(r)
    assert {"max_load_slip_m", "max_contact_violation_m", "load_dropped"} <= set(s)
    assert r.signals["contact_normal"][-1].min() > 0  # both contacts press


@pytest.mark.slow
def test_the_load_rests_on_its_support_before_the_grasp(held) -> None:
    r, _ = held
    before = ~r.grasp_active
    assert np.ptp(r.load_position[before], axis=0).max() == 0.0
    assert r.signals["load_supported"][before].all()


def test_too_weak_a_squeeze_drops_the_load() -> None:
    r, events = contact_run(0.3, duration=2.4)
    t_drop = mt.load_dropped(r)
    assert t_drop is not None and 2.0 <= t_drop < 2.4
    assert any(e.event == "drop" for e in events)
    k0 = np.flatnonzero(r.grasp_active)[0]
    fall = r.load_position[-1] - r.load_position[k0]
    assert fall[2] < -0.05  # it fell (gravity is -z)
    assert np.all(np.isfinite(r.q)) and np.max(np.abs(r.v)) < 100.0  # the arms go on without it


@pytest.mark.slow
@pytest.mark.parametrize("path", ["line", "arc"])
def test_the_papers_scenario_holds_the_load_without_creeping(path) -> None:
    """The paper's scenario (DSC, multisine disturbance, 4 s) with 1.5 times the
    squeeze the friction cone needs: the box is carried, the tips neither slip on
    it nor change their distance (measured: slip 0.09 um on the line, 0.24 um on
    the arc; the tip distance within 7.4 um of 0.25 m)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LoadEventWarning)
        scn = Scenario().with_options(
            reference={"path": path}, load={"safety": 1.5}, simulation={"plant_load": "contact"}
        )
        r = run(prepare(scn), "dsc", engine="python")
    assert r.success
    k = np.flatnonzero(r.grasp_active)[0] + 50  # from 50 ms after the grasp start
    width = np.linalg.norm(r.tip_positions[k:, 0] - r.tip_positions[k:, 1], axis=1)
    assert np.all(np.abs(width - 0.25) < 2e-4)
    assert mt.max_load_slip(r) < 1e-3
    assert mt.load_dropped(r) is None
