"""The generated tables of docs/robot_zoo.md and docs/defaults.md are what their
scripts render from the committed records (docs/records/*.json)."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = {
    "robot_zoo": ("docs/robot_zoo.py", "docs/robot_zoo.md"),
    "defaults": ("docs/defaults_study.py", "docs/defaults.md"),
}


def _script(path: str):  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location(Path(path).stem, ROOT / path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("topic", list(PAGES))
def test_generated_blocks_match_their_record(topic: str) -> None:
    script, page = PAGES[topic]
    record = json.loads((ROOT / "docs" / "records" / f"{topic}.json").read_text(encoding="utf-8"))
    assert set(record) == {"meta", "figures"} and {"command", "date", "machine", "engine"} <= set(record["meta"])
    text = (ROOT / page).read_text(encoding="utf-8")
    blocks = _script(script).render(record)
    assert blocks
    for name, body in blocks.items():
        m = re.search(rf"<!-- gen:{topic}\.{name}:begin -->\n(.*?)\n<!-- gen:{topic}\.{name}:end -->", text, re.S)
        assert m is not None, f"{page} has no block {topic}.{name}"
        assert m.group(1) == body, f"{page}: block {topic}.{name} differs from its record; run {script}"


def test_the_zoo_holds_its_bounds() -> None:
    record = json.loads((ROOT / "docs" / "records" / "robot_zoo.json").read_text(encoding="utf-8"))
    zoo = _script("docs/robot_zoo.py")
    rows = record["figures"]["rows"]
    assert len(rows) >= 20 and any(r.get("load") for r in rows)
    assert [r["robot"] for r in rows if r["breaks"]] == []
    for r in rows:
        for e in r["controllers"].values():
            assert e["tip_m"] <= zoo.BOUNDS["tip_m"] and e["joint_rad"] <= zoo.BOUNDS["joint_rad"]
