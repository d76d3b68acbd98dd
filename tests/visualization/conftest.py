"""Fixtures of the playback tests."""

from __future__ import annotations

import pytest
from vis_support import make_fake_result

from dsc_framework.results.result import SimulationResult


@pytest.fixture(scope="module")
def run2s() -> SimulationResult:
    return make_fake_result(2.0)
