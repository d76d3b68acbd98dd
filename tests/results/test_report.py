"""The run table: only the columns that apply, and the saturation note."""

from __future__ import annotations

import pytest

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


def test_metrics_json_is_strict_json() -> None:
    import json

    import numpy as np

    from dsc_framework.results.report import metrics_json

    doc = {"a": float("nan"), "b": [1.0, float("inf"), np.float64(2.0)], "c": {"d": np.array([np.nan, 3.0])}}
    text = metrics_json(doc)
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c}")) == {
        "a": None,
        "b": [1.0, None, 2.0],
        "c": {"d": [None, 3.0]},
    }


def test_outcome_text_and_column() -> None:
    from dsc_framework.results.report import outcome_text

    assert outcome_text({}) == "tracked" and outcome_text({"outcome": "tracked"}, None, 1.0) == "tracked"
    lost = {"outcome": "lost", "tracking_lost": {"time": 0.3125, "joint": "j1", "error": 0.5, "bound": 0.2}}
    assert outcome_text(lost) == "lost at 0.312 s"
    failure = {"kind": "diverged", "time": 0.4125, "tick": 412, "message": "..."}
    assert outcome_text({"outcome": "diverged"}, failure, end_time=0.41) == "diverged at 0.412 s"
    assert outcome_text({"outcome": "diverged"}, None, end_time=0.41) == "diverged at 0.41 s"
    assert outcome_text({"outcome": "failed"}) == "failed"
    m = mt.summary_record(synthetic())
    table = run_table({"dsc": m, "smc": {**m, "outcome": "diverged"}, "ctc": {"outcome": "failed"}}, load=False)
    rows = {line.split()[0]: line for line in table.splitlines()[2:5]}
    assert table.splitlines()[0].endswith("outcome")
    assert rows["dsc"].endswith(" tracked") and rows["smc"].endswith(" diverged")
    assert rows["ctc"].split()[1:] == ["-"] * 7 + ["failed"]  # a run without figures
    given = run_table({"smc": {**m, "outcome": "diverged"}}, load=False, outcomes={"smc": "diverged at 0.5 s"})
    assert given.splitlines()[2].endswith(" diverged at 0.5 s")
