"""The documentation's citations hold: src/ cites only the project's own
docs/paper.md (never a file outside the repository), every erratum, choice and
section it cites exists there, every test docs/paper.md names exists, and every
dotted ``dsc_framework.…`` name in the sources and the docs resolves."""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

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
