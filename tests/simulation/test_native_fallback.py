"""Which engine "auto" gives on this machine, when the machine says what to expect.

``DSC_FRAMEWORK_EXPECT_ENGINE=python`` (CI's compiler-hidden pass: no ``g++`` on
PATH, an empty module cache) makes these tests assert that engine "auto" fell
back to the Python loop, with its one :class:`NativeUnavailableWarning`, and
that a run records the Python engine in ``meta["engine"]``; ``native`` asserts
the compiled engine. Without the variable they skip: which engine a machine
gets is not a property of the code.
"""

from __future__ import annotations

import os
import warnings

import pytest

from dsc_framework.config import Scenario, SimulationSection, prepare, run
from dsc_framework.simulation import native

EXPECT = os.environ.get("DSC_FRAMEWORK_EXPECT_ENGINE", "").strip().lower()
pytestmark = pytest.mark.skipif(
    not EXPECT, reason="DSC_FRAMEWORK_EXPECT_ENGINE is not set (CI's compiler-hidden pass sets it to python)"
)


def test_the_expectation_names_an_engine() -> None:
    assert EXPECT in ("native", "python"), f"DSC_FRAMEWORK_EXPECT_ENGINE={EXPECT!r}; valid: native, python"


def test_auto_resolves_to_the_expected_engine(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DSC_FRAMEWORK_ENGINE", raising=False)
    monkeypatch.setattr(native, "_warned", False)  # the fallback warns once per process: make it warn here
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        name, module = native.resolve_engine("auto", verbose=False)
    fallback = [w for w in caught if issubclass(w.category, native.NativeUnavailableWarning)]
    assert name == EXPECT
    if EXPECT == "python":
        assert module is None
        assert len(fallback) == 1, "the fallback to the Python engine must say why, once"
        assert str(fallback[0].message).startswith("using the Python engine: ")
    else:
        assert module is not None and not fallback


def test_a_run_records_the_expected_engine(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DSC_FRAMEWORK_ENGINE", raising=False)
    prepared = prepare(Scenario(simulation=SimulationSection(duration=0.02, plant_load="actual")))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", native.NativeUnavailableWarning)
        result = run(prepared, "dsc")
    assert result.meta["engine"] == EXPECT
