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
    """Bounds about 3 times the measured figures (Python engine): the tips'
    distance within 0.17 um of the box's width, the box's centre within
    0.35 um of the tips' mid-point, 0.32 um of slip over the 2 s, the deepest
    violation 92 nm."""
    r, events = held
    assert r.success and events == []  # neither a slip nor a drop
    k = np.flatnonzero(r.grasp_active)[0] + 50
    width = np.linalg.norm(r.tip_positions[k:, 0] - r.tip_positions[k:, 1], axis=1)
    assert np.all(np.abs(width - 0.25) < 5e-7)
    centre = r.tip_positions[k:].mean(axis=1)
    assert np.max(np.linalg.norm(r.load_position[k:] - centre, axis=1)) < 1e-6  # the box moves with the tips
    assert mt.max_load_slip(r) < 1e-6  # the tips stay put on the box
    assert (r.signals["contact_state"][k:] == 0).all()  # both stick throughout
    assert mt.load_dropped(r) is None and mt.load_slips(r) == [] and mt.slip_ticks(r).size == 0
    assert mt.max_contact_violation(r) < 3e-7
    s = mt.summary_record(r)
    assert {"max_load_slip_m", "max_contact_violation_m", "load_dropped"} <= set(s)
    assert r.signals["contact_normal"][-1].min() > 0  # both contacts press


@pytest.mark.slow
def test_the_load_rests_on_its_support_before_the_grasp(held) -> None:
    r, _ = held
    before = ~r.grasp_active
    assert np.ptp(r.load_position[before], axis=0).max() == 0.0
    assert r.signals["load_supported"][before].all()
    np.testing.assert_allclose(r.signals["support_force"][before], 9.81, rtol=1e-12)  # it carries the weight
    k0 = np.flatnonzero(r.grasp_active)[0]
    released = k0 + int(np.flatnonzero(~r.signals["load_supported"][k0:])[0])
    assert (r.signals["support_force"][released + 1 :] == 0.0).all()


def test_too_weak_a_squeeze_drops_the_load() -> None:
    """0.3 of the squeeze: the box slides off (the warnings name the times the
    metrics give: the first slip, and the drop)."""
    r, events = contact_run(0.3, duration=2.4)
    t_drop = mt.load_dropped(r)
    assert t_drop is not None and 2.0 <= t_drop < 2.4
    (slip,) = [e for e in events if e.event == "slip"]
    (drop,) = [e for e in events if e.event == "drop"]
    assert drop.time == t_drop and slip.time == mt.slip_ticks(r)[0]
    k0 = np.flatnonzero(r.grasp_active)[0]
    fall = r.load_position[-1] - r.load_position[k0]
    assert fall[2] < -0.05  # it fell (gravity is -z)
    assert np.all(np.isfinite(r.q)) and np.max(np.abs(r.v)) < 100.0  # the arms go on without it


@pytest.mark.slow
@pytest.mark.parametrize("path", ["line", "arc"])
def test_the_papers_scenario_holds_the_load_without_creeping(path) -> None:
    """The paper's scenario (DSC, multisine disturbance, 4 s) with 1.5 times the
    squeeze the friction cone needs: the box is carried, the tips neither slip on
    it nor change their distance (measured on the Python engine: slip 0.35 um on
    the line, 0.98 um on the arc; the tips' distance within 6.7 and 8.1 um of
    0.25 m; bounds 3 times those), and no slip is told (the solver's slip
    state may flick for a tick: 55 nm)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LoadEventWarning)
        scn = Scenario().with_options(
            reference={"path": path}, load={"safety": 1.5}, simulation={"plant_load": "contact"}
        )
        r = run(prepare(scn), "dsc", engine="python")
    assert r.success
    k = np.flatnonzero(r.grasp_active)[0] + 50  # from 50 ms after the grasp start
    width = np.linalg.norm(r.tip_positions[k:, 0] - r.tip_positions[k:, 1], axis=1)
    slip, spread = {"line": (3.5e-7, 6.7e-6), "arc": (9.8e-7, 8.1e-6)}[path]
    assert np.all(np.abs(width - 0.25) < 3 * spread)
    assert mt.max_load_slip(r) < 3 * slip
    assert mt.load_dropped(r) is None and mt.load_slips(r) == []
    assert not [w for w in caught if isinstance(w.message, LoadEventWarning)]
