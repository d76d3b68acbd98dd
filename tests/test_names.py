"""Names that become file names: the pattern, and every place a name comes
from (a scenario's controller tables and run list, --controller, an entry
point, a sweep's name and results file) refused before anything runs, with
nothing written outside --out."""

import importlib.metadata
from pathlib import Path

import pytest

from dsc_framework import ConfigError, InputError
from dsc_framework.cli import main
from dsc_framework.control import CONTROLLERS, ENTRY_POINT_GROUP
from dsc_framework.names import NAME_MAX, NAME_PATTERN, check_name, is_valid_name, shown
from dsc_framework.sweep import load_sweep

BAD = ["../../x", "/abs/path", "a/b", "a\\b", "..", ".hidden", "nul\0byte", "new\nline", "tab\tx", "", "x" * 101]
GOOD = ["dsc", "smc_fast", "my-ctrl.v2", "a+b", "X1", "0", "x" * NAME_MAX]


@pytest.mark.parametrize("name", GOOD)
def test_valid_names(name: str) -> None:
    assert is_valid_name(name) and check_name(name, "controller name", "--controller") == name


@pytest.mark.parametrize("name", BAD)
def test_invalid_names_are_refused_naming_the_source_and_the_pattern(name: str) -> None:
    assert not is_valid_name(name)
    with pytest.raises(InputError, match="from --controller is not a valid file name") as info:
        check_name(name, "controller name", "--controller")
    assert NAME_PATTERN in str(info.value) and "\n" not in str(info.value)
    assert info.value.key == "--controller" and info.value.value == name


def test_non_strings_are_invalid() -> None:
    assert not is_valid_name(None) and not is_valid_name(3)


def test_shown_cuts_long_values() -> None:
    assert shown("abc") == "'abc'"
    long = shown("x" * 10_000)
    assert len(long) < 100 and "(10002 chars)" in long


def _no_files_outside(root: Path, out: Path) -> None:
    """Nothing but ``out`` (and the inputs) under ``root``; no x.npz / x.csv anywhere above."""
    for found in [*root.parent.rglob("x.npz"), *root.parent.rglob("x.csv")]:
        raise AssertionError(f"written outside --out: {found}")
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize("name", ["../../x", "/tmp/x", "a\\nb"])
def test_a_traversal_name_in_a_controller_table_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    name = name.replace("\\n", "\n")
    toml = tmp_path / "s.toml"
    key = name.replace("\\", "\\\\").replace("\n", "\\n")
    toml.write_text(
        f'[simulation]\nduration = 0.1\n[controllers]\nrun = ["{key}"]\n[controllers."{key}"]\nclass = "dsc"\n'
    )
    out = tmp_path / "deep" / "out"
    rc = main(["run", str(toml), "--out", str(out), "--no-html", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    assert f"{toml}, line 4: controllers.run[0]: controller name" in err and NAME_PATTERN in err
    assert "from [controllers] run[0] is not a valid file name" in err
    _no_files_outside(tmp_path, out)


def test_a_traversal_name_on_the_command_line_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "deep" / "out"
    rc = main(["run", "--duration", "0.1", "--controller", "dsc,../../x", "--out", str(out), "--no-html", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert "controller name '../../x' from --controller is not a valid file name (a path separator)" in err
    _no_files_outside(tmp_path, out)


def test_an_entry_point_with_a_traversal_name_is_left_out(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    real = importlib.metadata.entry_points

    def entry_points(**kw):
        if kw.get("group") == ENTRY_POINT_GROUP:
            value = "dsc_framework.control.computed_torque:ComputedTorque"
            return [
                importlib.metadata.EntryPoint("../../x", value, ENTRY_POINT_GROUP),
                importlib.metadata.EntryPoint("ok_name", value, ENTRY_POINT_GROUP),
            ]
        return real(**kw)

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)
    CONTROLLERS.refresh()
    try:
        with pytest.warns(UserWarning, match=r"entry point '\.\./\.\./x' .* is left out of the controller registry"):
            names = list(CONTROLLERS)
        assert "ok_name" in names and "../../x" not in names
        out = tmp_path / "deep" / "out"
        rc = main(["run", "--duration", "0.1", "--controller", "../../x", "--out", str(out), "--no-html", "--quiet"])
        assert rc == 2 and "from --controller is not a valid file name" in capsys.readouterr().err
        _no_files_outside(tmp_path, out)
    finally:
        monkeypatch.undo()
        CONTROLLERS.refresh()


@pytest.mark.parametrize(
    "table, match, line",
    [
        ('[sweep]\nname = "../../x"\n', r"sweep name '\.\./\.\./x' from \[sweep\] name is not a valid file name", 2),
        ('[sweep]\nname = "a\\u0000b"\n', r"sweep name 'a\\x00b' from \[sweep\] name .* \(a control character\)", 2),
        ('[sweep]\nresults = "../r.csv"\n', r"results file name '\.\./r\.csv' from \[sweep\] results", 2),
        ('[sweep]\nresults = ".dsc-sim-files.json"\n', r"results file name '\.dsc-sim-files\.json' .*leading dot", 2),
    ],
)
def test_bad_sweep_names_are_refused(tmp_path: Path, table: str, match: str, line: int) -> None:
    path = tmp_path / "sweep.toml"
    path.write_text(table + "[base]\nduration = 0.1\n")
    with pytest.raises(ConfigError, match=match) as info:
        load_sweep(path)
    assert info.value.line == line


def test_a_sweep_file_whose_stem_is_no_name_needs_a_name(tmp_path: Path) -> None:
    path = tmp_path / ".hidden.toml"
    path.write_text("[base]\nduration = 0.1\n")
    with pytest.raises(ConfigError, match=r"from the sweep file's name \(\[sweep\] name\)"):
        load_sweep(path)
    path.write_text('[sweep]\nname = "ok"\n[base]\nduration = 0.1\n')
    assert load_sweep(path).name == "ok"
