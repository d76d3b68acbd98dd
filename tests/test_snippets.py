"""The documentation's code runs as written.

Every ```` ```python ```` block of README.md and docs/*.md runs here, each in a
fresh interpreter (a fresh namespace) in a temporary folder per page, with a
time limit, unless its first line says it is a fragment (``# fragment: why``;
it is then only compiled). The leading comment lines of a block may say:

* ``# file: NAME.py``: the block is the file NAME.py that the page's other
  blocks use (``import my_controller``); it is written into the page's folder
  before any of the page's blocks runs, and runs itself as ``python NAME.py``;
* ``# args: A B``: the command-line arguments it runs with (a script the page
  shows with its commands);
* ``# slow``: the block takes more than a few seconds (it runs with ``-m slow``);
* ``# needs: EXTRA``: it needs an optional extra of pyproject.toml (``robots``,
  ``mujoco``, ``sweep``, ``pandas``), and is skipped, saying so, where it is not
  installed.

A ``print(...)`` whose line ends in ``# -> TEXT`` shows its output: the block's
output must contain each such TEXT, in order.

The page's folder links the repository's ``examples/`` and ``urdf/``, since the
pages' code names files relative to the repository's root.

The shell blocks' ``dsc-sim`` commands are parsed by the command line's own
parser (the subcommand and its options exist; ``--help``-level, nothing
runs), and the ``examples/`` files they name exist.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shlex
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest

import dsc_framework
from dsc_framework import cli
from dsc_framework.model.robots import has_example_robot_data

ROOT = Path(__file__).resolve().parents[1]
PAGES = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))
FENCE = re.compile(r"^```(?P<lang>[\w-]*)[^\n]*\n(?P<body>.*?)^```[ \t]*$", re.S | re.M)


def _importable(name: str) -> Callable[[], bool]:
    return lambda: importlib.util.find_spec(name) is not None


#: How to tell that an optional extra (pyproject.toml) is installed.
EXTRAS: dict[str, Callable[[], bool]] = {
    "robots": has_example_robot_data,
    "mujoco": _importable("mujoco"),
    "sweep": _importable("dask"),
    "pandas": _importable("pandas"),
}
#: Time limits [s] of a quick and of a slow block (our choice: generous for a shared 2-core machine).
TIMEOUT = {False: 120, True: 900}


@dataclass
class Block:
    page: Path
    line: int
    lang: str
    body: str
    fragment: str | None = None
    file: str | None = None
    args: list[str] = field(default_factory=list)
    slow: bool = False
    needs: list[str] = field(default_factory=list)

    @property
    def id(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path, text: str | None = None) -> list[Block]:
    """The fenced blocks of a page (or of ``text``), with the directives of their leading comment lines."""
    text = page.read_text(encoding="utf-8") if text is None else text
    out = []
    for m in FENCE.finditer(text):
        b = Block(page, text[: m.start()].count("\n") + 1, m.group("lang"), m.group("body"))
        for line in b.body.splitlines():
            directive = re.match(r"#\s*(fragment|file|args|slow|needs)\b:?\s*(.*)$", line.strip())
            if not directive:
                break
            key, value = directive.groups()
            if key == "fragment":
                b.fragment = value or "(no reason given)"
            elif key == "file":
                b.file = value
            elif key == "args":
                b.args = shlex.split(value)
            elif key == "needs":
                b.needs += value.replace(",", " ").split()
            else:
                b.slow = True
        out.append(b)
    return out


PYTHON = [b for page in PAGES for b in blocks(page) if b.lang in ("python", "py")]
SHELL = [b for page in PAGES for b in blocks(page) if b.lang in ("bash", "sh", "shell", "console", "")]


def expected_output(body: str) -> list[str]:
    """The outputs a block shows: the TEXT of each ``print(...)  # -> TEXT`` line."""
    return [m.group(1).strip() for m in re.finditer(r"^\s*print\(.*#\s*->\s*(.+)$", body, re.M)]


def _param(b: Block) -> object:
    return pytest.param(b, id=b.id, marks=[pytest.mark.slow] if b.slow else [])


def test_blocks_found() -> None:
    """The extraction sees the pages' code (a broken pattern would pass every test below)."""
    assert len(PYTHON) >= 8 and len(SHELL) >= 5
    assert any(b.file == "my_controller.py" for b in PYTHON)


def test_directives_are_read() -> None:
    fake = "x\n```python\n# file: a.py\n# args: one 'two three'\n# slow\nprint(1)\n```\n"
    fake += "```python\n# fragment: why\nq\n```\n"
    first, second = blocks(ROOT / "README.md", fake)
    assert (first.file, first.args, first.slow, first.fragment, first.line) == (
        "a.py",
        ["one", "two three"],
        True,
        None,
        2,
    )
    assert (second.fragment, second.file) == ("why", None)
    assert all(extra in EXTRAS for b in PYTHON for extra in b.needs), "a block needs an extra this test does not know"
    assert expected_output("x = 1\nprint(x)  # -> 1\nprint(2)\n  print(f(3))   # ->  [0.5 2]\n") == ["1", "[0.5 2]"]


@pytest.fixture(scope="module")
def page_dirs(tmp_path_factory: pytest.TempPathFactory) -> dict[Path, Path]:
    """A folder per page, holding the page's ``# file:`` blocks and links to examples/ and urdf/."""
    dirs = {}
    for page in PAGES:
        d = tmp_path_factory.mktemp(page.stem)
        for name in ("examples", "urdf"):
            (d / name).symlink_to(ROOT / name, target_is_directory=True)
        for b in blocks(page):
            if b.file and b.lang in ("python", "py"):
                (d / b.file).write_text(b.body, encoding="utf-8")
        dirs[page] = d
    return dirs


def _env(folder: Path) -> dict[str, str]:
    """The child's environment: this test run's dsc_framework first, the page's folder on the path, no windows."""
    package_root = str(Path(dsc_framework.__file__).resolve().parents[1])
    path = os.pathsep.join([str(folder), package_root, os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return {**os.environ, "PYTHONPATH": path, "MPLBACKEND": "Agg", "PYTHONDONTWRITEBYTECODE": "1"}


@pytest.mark.parametrize("block", [_param(b) for b in PYTHON])
def test_python_block_runs(block: Block, page_dirs: dict[Path, Path]) -> None:
    code = compile(block.body, block.id, "exec")  # a fragment must at least be Python
    assert code is not None
    if block.fragment is not None:
        return
    for extra in block.needs:
        if not EXTRAS[extra]():
            pytest.skip(f"{block.id} needs the optional extra: pip install 'dsc_framework[{extra}]'")
    folder = page_dirs[block.page]
    script = folder / (block.file or f"snippet_{block.line}.py")
    if not block.file:
        script.write_text(block.body, encoding="utf-8")
    try:
        proc = subprocess.run(
            [sys.executable, script.name, *block.args],
            cwd=folder,
            env=_env(folder),
            capture_output=True,
            text=True,
            timeout=TIMEOUT[block.slow],
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"{block.id} took more than {TIMEOUT[block.slow]} s (mark it '# slow' if it is meant to)")
    assert proc.returncode == 0, f"{block.id} failed (rc {proc.returncode}):\n{proc.stderr[-3000:]}"
    out, at = proc.stdout, 0
    for want in expected_output(block.body):
        found = out.find(want, at)
        assert found >= 0, f"{block.id} shows the output {want!r}; it printed:\n{out[at:][-2000:]}"
        at = found + len(want)


def dsc_sim_commands(block: Block) -> list[list[str]]:
    """The ``dsc-sim`` commands of a shell block: the arguments after ``dsc-sim``.
    In a block without a language (a transcript) only the ``$ `` lines are commands."""
    out = []
    for raw in block.body.splitlines():
        line = raw.strip()
        if block.lang in ("", "console"):
            if not line.startswith("$ "):
                continue
            line = line[2:]
        for part in re.split(r"&&|\|\||;|\|", line):
            try:
                tokens = shlex.split(part, comments=True)
            except ValueError:
                continue
            for i, tok in enumerate(tokens):
                if Path(tok).name == "dsc-sim":
                    out.append(tokens[i + 1 :])
                    break
    return out


def test_shell_commands_are_found() -> None:
    fake = Block(ROOT, 1, "", "$ dsc-sim run --quiet   # a comment\ndsc-sim: error: not a command\n$ ls\n")
    assert dsc_sim_commands(fake) == [["run", "--quiet"]]
    fake = Block(ROOT, 1, "bash", "python3 -m venv .venv && .venv/bin/dsc-sim run x.toml\n")
    assert dsc_sim_commands(fake) == [["run", "x.toml"]]


COMMANDS = [(b, args) for b in SHELL for args in dsc_sim_commands(b)]


def test_commands_found() -> None:
    assert len(COMMANDS) >= 6
    assert any(args[:1] == ["sweep"] for _, args in COMMANDS)


@pytest.mark.parametrize("block, args", [pytest.param(b, a, id=f"{b.id}:{' '.join(a)}") for b, a in COMMANDS])
def test_shell_command_parses(block: Block, args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    try:
        cli._parser().parse_args(args)
    except SystemExit as e:
        err = capsys.readouterr().err.strip().splitlines()
        assert e.code == 0, f"{block.id}: 'dsc-sim {' '.join(args)}' does not parse: {err[-1] if err else e.code}"
    missing = [a for a in args if a.startswith("examples/") and not (ROOT / a).exists()]
    assert not missing, f"{block.id}: 'dsc-sim {' '.join(args)}' names files that do not exist: {missing}"


def test_a_wrong_option_is_caught(capsys: pytest.CaptureFixture[str]) -> None:
    """The parse check can fail: an option the command does not have exits with status 2."""
    with pytest.raises(SystemExit) as e:
        cli._parser().parse_args(["run", "--no-such-option"])
    assert e.value.code == 2
    assert "unrecognized arguments: --no-such-option" in capsys.readouterr().err
