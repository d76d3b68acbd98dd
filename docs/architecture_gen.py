"""Regenerate the layer table of docs/architecture.md from the code.

The section between the markers ``<!-- layers:begin -->`` and
``<!-- layers:end -->`` is written by this script: every package of
``src/dsc_framework`` (and the top-level modules), its modules with the first
line of their docstrings, and the packages it imports, in an order where each
imports only those above it. ``tests/test_docs.py::test_architecture_layers_are_current``
fails when the page is out of date: run ``python docs/architecture_gen.py``
after moving code.
"""

from __future__ import annotations

import ast
import sys
from graphlib import CycleError, TopologicalSorter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "src" / "dsc_framework"
PAGE = ROOT / "docs" / "architecture.md"
BEGIN, END = "<!-- layers:begin -->", "<!-- layers:end -->"


def unit_of(path: Path) -> str:
    """The layer a file belongs to: its top-level package, or the module itself."""
    rel = path.relative_to(PKG)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def module_name(path: Path) -> str:
    rel = path.relative_to(PKG).with_suffix("")
    parts = [p for p in rel.parts if p != "__init__"]
    return ".".join(parts) if parts else "__init__"


def imported_units(path: Path) -> set[str]:
    """Layers this file imports (relative or absolute imports of the package)."""
    tree = ast.parse(path.read_text())
    here = module_name(path).split(".")
    is_pkg = path.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here if is_pkg else here[:-1]
                base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                target = base + (node.module.split(".") if node.module else [])
                if not target and node.module is None:
                    target = [alias.name for alias in node.names][:1]
                elif not node.module:
                    target = target + [node.names[0].name]
            elif node.module and node.module.startswith("dsc_framework"):
                target = node.module.split(".")[1:]
            else:
                continue
            if target:
                found.add(target[0])
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("dsc_framework."):
                    found.add(alias.name.split(".")[1])
    return found


def first_line(path: Path) -> str:
    """The docstring's first sentence (of its first paragraph; at most about 150 characters)."""
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    para = " ".join(doc.strip().split("\n\n")[0].split())
    if not para:
        return "(no docstring)"
    if ". " in para:
        para = para.split(". ")[0] + "."
    if len(para) > 150:
        para = para[:147].rsplit(" ", 1)[0] + " ..."
    return para.replace("|", "\\|")


def layers() -> list[tuple[str, list[tuple[str, str]], list[str]]]:
    files = sorted(p for p in PKG.rglob("*.py"))
    units: dict[str, list[Path]] = {}
    for f in files:
        units.setdefault(unit_of(f), []).append(f)
    units.pop("__init__", None)
    deps = {
        u: sorted({d for f in fs for d in imported_units(f)} - {u, "__init__", "__version__"})
        for u, fs in units.items()
    }
    try:
        order = list(TopologicalSorter({u: [d for d in ds if d in units] for u, ds in deps.items()}).static_order())
    except CycleError as exc:
        raise SystemExit(f"the layers import each other in a cycle: {exc.args[1]}") from None
    out = []
    for u in order:
        mods = [(module_name(f), first_line(f)) for f in units[u]]
        out.append((u, mods, [d for d in deps[u] if d in units]))
    return out


def section() -> str:
    rows = [BEGIN, "", "| layer | imports | modules: purpose |", "|---|---|---|"]
    for unit, mods, deps in layers():
        cells = "<br>".join(f"`{m}`: {doc}" for m, doc in mods)
        rows.append(f"| `{unit}` | {', '.join(f'`{d}`' for d in deps) or '-'} | {cells} |")
    rows += ["", END]
    return "\n".join(rows)


def render(text: str) -> str:
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{PAGE} has no {BEGIN} ... {END} section")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + section() + tail


def main() -> int:
    new = render(PAGE.read_text())
    if "--check" in sys.argv:
        return 0 if new == PAGE.read_text() else 1
    PAGE.write_text(new)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
