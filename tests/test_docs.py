"""The documentation holds: src/ cites only the project's own docs/paper.md
(never a file outside the repository), every erratum, choice and section it
cites exists there, every test docs/paper.md names exists, every dotted
``dsc_framework.…`` name in the sources and the docs resolves; every
published figure is its record's (docs/published.py: the generated blocks
re-rendered, the marked figures at their printed precision); one version."""

from __future__ import annotations

import ast
import importlib
import importlib.util
import re
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PAPER = ROOT / "docs" / "paper.md"

DOTTED = re.compile(r"\bdsc_framework(?:\.[A-Za-z_][A-Za-z0-9_]*)+")
ERRATUM_CITE = re.compile(r"\berrat(?:um|a)\s+(E\d+)(?:\s+and\s+(E\d+))?")
ID_CITE = re.compile(r"docs/paper\.md,\s+([EC]\d+)")
SECTION_CITE = re.compile(r"docs/paper\.md#([A-Za-z0-9-]+)")
OLD_ERRATUM = re.compile(r"\berrat(?:um|a)\s+\d")
TEST_CITE = re.compile(r"`(tests/(?:\w+/)?test_\w+\.py)::(test_\w+)`")


def _text_files(root: Path) -> list[Path]:
    """The text files under root (no caches, no binaries such as built extensions)."""
    out = []
    for p in sorted(root.rglob("*")):
        if p.is_file() and "__pycache__" not in p.parts and b"\0" not in p.read_bytes():
            out.append(p)
    return out


def _anchors() -> set[str]:
    return set(re.findall(r'<a id="([A-Za-z0-9-]+)"></a>', PAPER.read_text(encoding="utf-8")))


def resolves(name: str) -> bool:
    """Whether ``a.b.c`` names a module, or an attribute reached from the
    longest importable module prefix."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ModuleNotFoundError:
            continue
        for attr in parts[k:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def test_src_never_cites_scenario_md() -> None:
    hits = [
        f"{p.relative_to(ROOT)}:{i}"
        for p in _text_files(SRC)
        for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
        if "SCENARIO.md" in line
    ]
    assert not hits, f"cite docs/paper.md instead of SCENARIO.md at: {hits}"


def test_cited_errata_choices_and_sections_exist_in_paper_md() -> None:
    anchors = _anchors()
    assert {f"E{i}" for i in range(1, 7)} <= anchors  # the paper's six errata
    cited: dict[str, list[str]] = {}
    old_style = []
    for p in _text_files(SRC):
        text = p.read_text(encoding="utf-8")
        where = str(p.relative_to(ROOT))
        for m in ERRATUM_CITE.finditer(text):
            for ident in m.groups():
                if ident:
                    cited.setdefault(ident, []).append(where)
        for pattern in (ID_CITE, SECTION_CITE):
            for m in pattern.finditer(text):
                cited.setdefault(m.group(1), []).append(where)
        old_style += [f"{where}: {m.group(0)!r}" for m in OLD_ERRATUM.finditer(text)]
    assert cited, "src/ cites no erratum or choice of docs/paper.md"
    missing = {ident: files for ident, files in cited.items() if ident not in anchors}
    assert not missing, f"cited in src/ but not defined in docs/paper.md: {missing}"
    assert not old_style, f"erratum cited by number, not by its id E<n>: {old_style}"


def test_tests_named_in_paper_md_exist() -> None:
    named = TEST_CITE.findall(PAPER.read_text(encoding="utf-8"))
    assert len(named) >= 6  # at least one check per erratum
    missing = []
    for path, name in named:
        file = ROOT / path
        defined = (
            {n.name for n in ast.walk(ast.parse(file.read_text(encoding="utf-8"))) if isinstance(n, ast.FunctionDef)}
            if file.is_file()
            else set()
        )
        if name not in defined:
            missing.append(f"{path}::{name}")
    assert not missing, f"docs/paper.md names tests that do not exist: {missing}"


def test_links_inside_paper_md_exist() -> None:
    links = set(re.findall(r"\]\(#([A-Za-z0-9-]+)\)", PAPER.read_text(encoding="utf-8")))
    assert links, "docs/paper.md links none of its own anchors"
    assert not links - _anchors(), f"docs/paper.md links anchors it does not define: {links - _anchors()}"


def test_every_erratum_names_a_check() -> None:
    text = PAPER.read_text(encoding="utf-8")
    sections = re.split(r'<a id="(E\d+)"></a>', text)[1:]
    for ident, body in zip(sections[::2], sections[1::2], strict=True):
        body = body.split("<a id=")[0]
        assert TEST_CITE.search(body), f"erratum {ident} in docs/paper.md names no test"


def test_dotted_names_resolve() -> None:
    files = [p for p in _text_files(SRC) if p.suffix in (".py", ".cpp")]
    files += sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
    names: dict[str, str] = {}
    for p in files:
        for m in DOTTED.finditer(p.read_text(encoding="utf-8")):
            names.setdefault(m.group(0), str(p.relative_to(ROOT)))
    assert "dsc_framework.verify.appendix" in names  # the scan sees docs/paper.md
    # Not Python names: the entry point group under which packages register controllers.
    names.pop("dsc_framework.controllers", None)
    broken = {name: where for name, where in names.items() if not resolves(name)}
    assert not broken, f"dotted names that do not resolve (name: first file): {broken}"


def test_resolves_tells_names_apart() -> None:
    assert resolves("dsc_framework.simulation.simulate")
    assert resolves("dsc_framework.model.robot.RobotModel.mass_matrix")
    assert not resolves("dsc_framework.simulate_nothing")
    assert not resolves("dsc_framework.model.robot.NoSuchThing")


def test_architecture_layers_are_current() -> None:
    """docs/architecture.md's layer table is what docs/architecture_gen.py makes from the code."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("architecture_gen", ROOT / "docs" / "architecture_gen.py")
    assert spec is not None and spec.loader is not None
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    page = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    assert gen.render(page) == page, "run: python docs/architecture_gen.py"


# --- the published figures (docs/published.py's convention) -----------------------


def _import(path: Path) -> Any:
    spec = importlib.util.spec_from_file_location(f"docs_{path.stem}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


PUBLISHED = _import(ROOT / "docs" / "published.py")
MEASURE_HINT = "re-measure (python docs/measure.py --all) or re-render (python docs/measure.py --render)"


def _page_name(page: Path) -> str:
    return str(page.relative_to(ROOT))


def test_records_follow_the_convention() -> None:
    records = PUBLISHED.records()
    assert records, "docs/records holds no record"
    for topic, rec in records.items():
        meta = rec.get("meta")
        assert isinstance(meta, dict), f"docs/records/{topic}.json has no meta"
        missing = [k for k in ("command", "date", "machine", "engine") if not meta.get(k)]
        assert not missing, f"docs/records/{topic}.json: meta lacks {missing}"
        assert isinstance(rec.get("figures"), dict), f"docs/records/{topic}.json: figures is not an object"
        script = PUBLISHED.script_of(topic, rec)
        assert script.is_file(), f"docs/records/{topic}.json names the script {script.name}, which does not exist"


def test_generated_blocks_are_current() -> None:
    """Every ``<!-- gen:TOPIC.BLOCK:begin -->`` block is what its record's script renders."""
    records = PUBLISHED.records()
    renders: dict[str, dict[str, str]] = {}
    stale, unknown, seen = [], [], 0
    for page in PUBLISHED.PAGES:
        text = page.read_text(encoding="utf-8")
        begins = re.findall(r"<!-- gen:([A-Za-z0-9_.-]+):begin -->", text)
        blocks = list(PUBLISHED.BLOCK.finditer(text))
        assert len(begins) == len(blocks), f"{_page_name(page)}: a gen block without its matching end marker"
        for m in blocks:
            topic, block = m.group("topic"), m.group("block")
            where = f"{_page_name(page)}: gen:{topic}.{block}"
            if topic not in records:
                unknown.append(f"{where} (no docs/records/{topic}.json)")
                continue
            if topic not in renders:
                script = PUBLISHED.script_of(topic, records[topic])
                renders[topic] = _import(script).render(records[topic])
            if block not in renders[topic]:
                unknown.append(f"{where} (its script renders {sorted(renders[topic])})")
            elif m.group("body").strip("\n") != renders[topic][block].strip("\n"):
                stale.append(where)
            seen += 1
    assert not unknown, f"blocks without a record or renderer: {unknown}"
    assert not stale, f"blocks that differ from their records: {stale}; {MEASURE_HINT}"
    assert seen >= 5


def test_marked_figures_match_their_records() -> None:
    """Every ``<!-- fig:TOPIC.KEY -->...<!-- /fig -->`` prints its record's value at its printed precision."""
    records = PUBLISHED.records()
    problems, seen = [], 0
    for page in PUBLISHED.PAGES:
        text = page.read_text(encoding="utf-8")
        assert text.count("<!-- fig:") == len(PUBLISHED.FIGURE.findall(text)), f"{_page_name(page)}: a bad fig marker"
        for m in PUBLISHED.FIGURE.finditer(text):
            line = text[: m.start()].count("\n") + 1
            where = f"{_page_name(page)}:{line} fig:{m.group('topic')}.{m.group('key')}"
            rec = records.get(m.group("topic"))
            if rec is None:
                problems.append(f"{where}: no docs/records/{m.group('topic')}.json")
                continue
            try:
                value = PUBLISHED.lookup(rec["figures"], m.group("key"))
            except (KeyError, IndexError):
                problems.append(f"{where}: the record has no such key")
                continue
            why = PUBLISHED.check_figure(value, m.group("text"), m.group("unit"), where)
            if why:
                problems.append(why)
            seen += 1
    assert not problems, f"marked figures that differ from their records ({MEASURE_HINT}):\n" + "\n".join(problems)
    assert seen >= 20


def test_the_figure_check_holds_the_printed_precision() -> None:
    check = PUBLISHED.check_figure
    assert check(3.43, "3.4 mm") is None
    assert check(3.46, "3.4 mm") is not None  # rounds to 3.5
    assert check(0.00343, "3.4 mm", "mm") is None  # the record in SI, printed in mm
    assert check(9.258e5, "9.3e5 N m") is None and check(9.35e5 + 1, "9.3e5") is not None
    assert check([0.171, 0.183], "0.17-0.18 s") is None  # a range
    assert check([0.183, 0.171], "0.17-0.18 s") is None  # a range, whatever the record's order
    assert check([2.423, 2.420], "2.42 s") is None  # one figure that both engines print alike
    assert check([2.423, 2.414], "2.42 s") is not None  # ... which they do not
    assert check(250.4, "250 times") is None and check(248.9, "250 times") is not None
    assert check(1.0, "1.0 and 2.0") is not None  # two numbers printed, one in the record
    assert check("text", "1.0") is not None


def test_figures_are_re_printed_at_their_digits() -> None:
    update = PUBLISHED.update_text
    assert update(0.0361, "3.4 mm", "mm") == "36.1 mm"
    assert update(1.0213e6, "9.3e5 N m") == "1.0e6 N m"
    assert update([0.171, 0.189], "0.17-0.18 s (22-23x)".split(" (")[0]) == "0.17-0.19 s"
    assert update([2.423, 2.420], "2.42 s") == "2.42 s"  # both engines print it alike
    assert update([0.0100, 0.0090], "9.1 mm", "mm") == "9.0-10.0 mm"  # they do not: their range
    page = "a <!-- fig:t.x|mm -->3.4 mm<!-- /fig --> b"
    assert (
        PUBLISHED.update_figures(page, {"t": {"figures": {"x": 0.0361}}})
        == "a <!-- fig:t.x|mm -->36.1 mm<!-- /fig --> b"
    )
    block = "<!-- gen:t.b:begin -->\nold\n<!-- gen:t.b:end -->"
    assert PUBLISHED.replace_blocks(block, "t", {"b": "new\n"}) == "<!-- gen:t.b:begin -->\nnew\n<!-- gen:t.b:end -->"
    assert PUBLISHED.lookup({"a": [{"b": 1}]}, "a.0.b") == 1
    assert PUBLISHED.lookup({"table/line/1.5/dsc/wall_s": 2.0}, "table/line/1.5/dsc/wall_s") == 2.0


def test_one_version() -> None:
    """The version is dsc_framework.__version__; pyproject.toml reads it and CHANGELOG.md's top entry names it."""
    tomllib = pytest.importorskip("tomllib", reason="tomllib is Python 3.11's")

    import dsc_framework

    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    assert project["tool"]["hatch"]["version"]["path"] == "src/dsc_framework/__init__.py"
    top = re.search(r"^## (\S+)", (ROOT / "CHANGELOG.md").read_text(encoding="utf-8"), re.M)
    assert top is not None and top.group(1) == dsc_framework.__version__


def test_ci_runs_the_readmes_test_command() -> None:
    """.ci/run's first step is README's test command, character for character, in a venv it made fresh."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"Install and pass the tests:\s*```bash\n(?P<cmd>[^\n]+)\n```", readme)
    assert m is not None, "README.md's set-up shows no test command"
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    steps = [line for line in ci if line.strip() and not line.lstrip().startswith("#")]
    assert m.group("cmd") in steps, f"'.ci/run' does not run README's test command {m.group('cmd')!r}"
    first_pip = next(i for i, line in enumerate(steps) if "pip install" in line)
    assert steps[first_pip] == m.group("cmd"), "README's test command must be the first install .ci/run does"
    assert "rm -rf .venv" in steps[:first_pip], "the README's command must run in a fresh venv"


def test_engines_figures_print_the_digits_they_share() -> None:
    """docs/measure.py prints a round-off-moved figure to the digits both engines give, else as a range."""
    agreed = _import(ROOT / "docs" / "measure.py").agreed
    assert agreed([2.423, 2.420], 3) == "2.42"
    assert agreed([2.105, 2.105], 3) == "2.105"
    assert agreed([0.0904, 0.0873], 1) == "0.1"
    assert agreed([90.413, 87.268], 1) == "87-90"
