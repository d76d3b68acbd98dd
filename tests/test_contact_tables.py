"""docs/contact.md's contact tables are the ones docs/contact_tables.py renders
from its record (docs/records/contact.json), and the record holds every
figure they show."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("contact_tables", ROOT / "docs" / "contact_tables.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_pages_blocks_are_rendered_from_the_record() -> None:
    script = _script()
    record = json.loads((ROOT / "docs" / "records" / "contact.json").read_text(encoding="utf-8"))
    assert {"command", "date", "machine", "engine"} <= set(record["meta"])
    page = (ROOT / "docs" / "contact.md").read_text(encoding="utf-8")
    blocks = script.render(record)
    assert set(blocks) == {"table", "release"}
    for name, body in blocks.items():
        found = re.search(rf"<!-- gen:contact\.{name}:begin -->\n(.*?)\n<!-- gen:contact\.{name}:end -->", page, re.S)
        assert found is not None, name
        assert found.group(1) == body, f"docs/contact.md's block {name} differs from its record: run the script"


def test_the_table_has_every_row() -> None:
    script = _script()
    record = json.loads((ROOT / "docs" / "records" / "contact.json").read_text(encoding="utf-8"))
    table = script.render(record)["table"]
    rows = [line for line in table.splitlines() if line.startswith("| line") or line.startswith("| arc")]
    assert len(rows) == len(script.PATHS) * len(script.SAFETIES) * len(script.CONTROLLERS)
