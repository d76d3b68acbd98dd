"""The matplotlib figures: overlapping runs stay distinguishable, log error axes
start where the data means something, 3-D tasks get three views."""

from __future__ import annotations

import dataclasses

import numpy as np

from dsc_framework.results import figures as fg
from tests.results.test_metrics import synthetic


def _run(name: str, z_amplitude: float = 0.0):
    r = synthetic()
    t = r.t
    tips = np.zeros((t.size, 2, 3))
    tips[:, 0, 0] = np.cos(t)
    tips[:, 1, 1] = np.sin(t)
    tips[:, :, 2] = z_amplitude * t[:, None]
    err = np.linspace(0.0, 1e-3, t.size)  # zero at t = 0, as a run that starts on its reference
    q = np.column_stack([err, 2 * err])
    return dataclasses.replace(
        r, q=q, tip_positions=tips, tip_references=tips.copy(), meta={**r.meta, "controller": name}
    )


def test_overlapping_runs_differ_in_style_and_marker() -> None:
    runs = [_run("dsc"), _run("smc"), _run("ctc"), _run("mine")]
    fig = fg.plot_joints(runs)
    lines = [ln for ln in fig.axes[0].get_lines() if ln.get_label() != "reference"]
    styles = {(ln.get_color(), str(ln.get_linestyle()), ln.get_marker()) for ln in lines}
    assert len(styles) == len(runs)
    assert all(ln.get_marker() not in (None, "None", "") for ln in lines)


def test_error_axis_ignores_the_zero_first_sample() -> None:
    fig = fg.plot_errors([_run("dsc"), _run("ctc")])
    bottom, top = fig.axes[0].get_ylim()
    assert bottom > 1e-8  # not the 1e-12 floor of a zero sample
    assert top >= 1e-3
    assert top / bottom <= 10 ** (fg.LOG_DECADES + 1)


def test_three_views_for_a_spatial_task() -> None:
    planar = fg.plot_tip_paths([_run("dsc")])
    spatial = fg.plot_tip_paths([_run("dsc", z_amplitude=0.05)])
    assert len([a for a in planar.axes if a.get_visible()]) == 1
    labels = [(a.get_xlabel(), a.get_ylabel()) for a in spatial.axes]
    assert labels == [("x [m]", "y [m]"), ("x [m]", "z [m]"), ("y [m]", "z [m]")]


def test_disturbance_shows_every_joint() -> None:
    r = _run("dsc")
    W = np.tile(np.sin(r.t)[:, None], (1, 2))  # the same W on both joints
    fig = fg.plot_disturbance(dataclasses.replace(r, disturbance=W))
    lines = fig.axes[0].get_lines()
    assert len(lines) == 2
    assert len({(str(ln.get_linestyle()), ln.get_marker()) for ln in lines}) == 2


def test_contact_forces_against_the_cone() -> None:
    r = _run("dsc")
    n = r.t.size
    r.signals["contact_normal"] = np.full((n, 2), 10.0)
    r.signals["contact_tangential"] = np.full((n, 2), 3.0)
    r.meta["load"] = {"mu": 0.35}
    fig = fg.plot_contact_forces([r])
    lines = fig.axes[0].get_lines()
    held = r.grasp_active
    assert np.allclose(lines[1].get_ydata()[held], 3.5)  # mu f_n
    assert np.allclose(lines[0].get_ydata()[held], 3.0)


def test_names_with_dollars_are_drawn_literally(tmp_path) -> None:
    """A joint, frame or run name holding ``$`` (mathtext's delimiter) is drawn as written."""
    r = dataclasses.replace(synthetic())
    r.meta = {
        "controller": "$x$ run",
        "tool_frames": ["$tip", "b$"],
        "robot": {"joint_names": ["$\\nope$", "j$2$"]},
    }
    written = fg.write_figures([r], tmp_path)
    assert all(p.stat().st_size > 1000 for p in written)
    fig = fg.plot_joints([r])
    titles = [ax.get_title() for ax in fig.axes if ax.get_visible()]
    assert titles == ["(a) \\$\\nope\\$", "(b) j\\$2\\$"]
    fig.canvas.draw()  # mathtext would fail on "$\nope$" (an unknown command)


def test_legends_name_runs_by_their_run_names() -> None:
    tuned = _run("smc")
    tuned.meta["run"] = "smc_tuned"
    failed = dataclasses.replace(
        _run("dsc"), meta={**_run("dsc").meta, "failure": {"kind": "diverged", "time": 0.4125, "tick": 412}}
    )
    for fig in (fg.plot_joints([_run("smc"), tuned, failed]), fg.plot_torques([_run("smc"), tuned, failed])):
        labels = [ln.get_label() for ln in fig.axes[0].get_lines() if ln.get_label() != "reference"]
        assert labels == ["SMC", "smc_tuned", "DSC (diverged at 0.412 s)"]
    # two runs of one controller class are drawn apart
    lines = [ln for ln in fg.plot_joints([_run("smc"), tuned]).axes[0].get_lines() if ln.get_label() != "reference"]
    assert len({(ln.get_color(), str(ln.get_linestyle())) for ln in lines}) == 2
