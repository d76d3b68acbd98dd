"""The run table: only the columns that apply, and the saturation note."""

from __future__ import annotations

from dsc_framework.results import metrics as mt
from dsc_framework.results.report import run_table, saturation_note
from tests.results.test_metrics import synthetic


def test_columns_follow_what_the_run_has() -> None:
    r = synthetic()
    plain = run_table({"dsc": mt.summary_record(r)}, load=False)
    assert "fric.use" not in plain and "orient" not in plain and "sat." not in plain and "slip" not in plain
    r.signals["tau_applied"] = r.tau.clip(-0.5, 0.5)
    limited = run_table({"a_long_name": mt.summary_record(r)}, load=True)
    assert "sat. [%]" in limited and "fric.use" in limited and "peak u is the applied torque" in limited
    assert limited.splitlines()[2].startswith("a_long_name ")


def test_saturation_note_names_the_joint() -> None:
    r = synthetic()
    assert saturation_note("dsc", mt.summary_record(r), ["j1", "j2"]) is None
    r.signals["tau_applied"] = r.tau.clip(-0.5, 0.5)
    note = saturation_note("dsc", mt.summary_record(r), ["j1", "j2"])
    assert note is not None and "'j1' saturated 100.0 %" in note and "0.5 N m beyond" in note
