"""The command line's option checks and its last line of defence: every
hostile input of the options, the scenario file and the robot file gives one
line and a non-zero exit status; scenario files import controller modules
only for the commands that run controllers."""

import os
import sys
from pathlib import Path

import pytest

from dsc_framework import cli as cli_module
from dsc_framework import urdf_path
from dsc_framework.cli import MESSAGE_MAX, main
from dsc_framework.cli_checks import check_zmq_url
from dsc_framework.errors import InputError


def one_line(capsys: pytest.CaptureFixture[str], rc: int, match: str, status: int = 2) -> str:
    err = capsys.readouterr().err
    assert rc == status, err
    assert err.count("\n") == 1 and err.startswith("dsc-sim: "), err
    assert "Traceback" not in err
    assert match in err, err
    return err


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("saved")
    args = ["run", "--duration", "0.1", "--controller", "dsc", "--no-html", "--no-figures", "--quiet"]
    assert main([*args, "--engine", "python", "--out", str(out)]) == 0
    return out / "dsc.npz"


@pytest.mark.parametrize(
    "args, match",
    [
        (["check-model", "paper_dual_arm", "--states", "0"], "--states must be an integer >= 1 and <= 10000, got 0"),
        (["check-model", "paper_dual_arm", "--states", "-5"], "--states must be an integer >= 1"),
        (["check-model", "paper_dual_arm", "--states", "100000000"], "--states must be an integer >= 1"),
        (["check-model", "paper_dual_arm", "--seed", "-1"], "--seed must be an integer >= 0 and <= 4294967295, got -1"),
        (["play", "x.npz", "--zmq-url", "not a url"], "--zmq-url 'not a url' is not a ZeroMQ address"),
        (["play", "x.npz", "--zmq-url", "tcp://127.0.0.1:99999"], "is not a ZeroMQ address"),
    ],
)
def test_bad_options_are_one_line(capsys: pytest.CaptureFixture[str], args: list[str], match: str) -> None:
    one_line(capsys, main(args), match)


def test_zmq_urls_and_hosts() -> None:
    assert check_zmq_url("tcp://127.0.0.1:6000") == "tcp://127.0.0.1:6000"
    with pytest.raises(InputError, match="tcp://HOST:PORT"):
        check_zmq_url("http://127.0.0.1:6000")
    from dsc_framework.visualization.server import bracketed

    assert bracketed("http://::1:7000/static/", "::1") == "http://[::1]:7000/static/"
    assert bracketed("http://127.0.0.1:7000/static/", "127.0.0.1") == "http://127.0.0.1:7000/static/"


def test_a_nul_in_a_path_is_one_line(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    one_line(capsys, main(["run", "--out", str(tmp_path / "a\0b")]), "holds a NUL character")
    rc = main(["run", "--duration", "0.1", "--out", str(tmp_path), "--html", str(tmp_path / "p\0.html")])
    one_line(capsys, rc, "holds a NUL character")


@pytest.mark.parametrize(
    "fps, match",
    [
        ("1e9", "fps must be a number > 0 and <= 1000"),
        ("0", "fps must be a positive number"),
        ("nan", "fps must be a positive number"),
    ],
)
def test_export_html_fps_is_bounded(
    saved_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], fps: str, match: str
) -> None:
    page = tmp_path / "p.html"
    one_line(capsys, main(["export-html", str(saved_run), str(page), "--fps", fps]), match)
    assert not page.exists()


def test_scenario_paths_that_are_not_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    one_line(capsys, main(["run", str(tmp_path), "--out", str(tmp_path / "o")]), "the scenario file is a folder")
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    rc = main(["run", str(fifo), "--out", str(tmp_path / "o")])
    one_line(capsys, rc, "the scenario file is not a regular file (a FIFO, socket or device)")
    rc = main(["frames", "--scenario", str(tmp_path / "none.toml")])
    one_line(capsys, rc, "scenario file not found")


def test_deep_and_huge_scenario_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    one_line(capsys, main(["run", str(deep), "--out", str(tmp_path / "o")]), "nested deeper than 32 levels")
    huge = tmp_path / "huge.toml"
    huge.write_text('[simulation]\nduration = "' + "x" * (9 * 1024 * 1024) + '"\n')
    one_line(
        capsys, main(["run", str(huge), "--out", str(tmp_path / "o")]), "a scenario or sweep file may hold at most"
    )
    assert not (tmp_path / "o").exists()


def test_a_long_value_is_not_echoed_whole(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    big = tmp_path / "big.toml"
    big.write_text('[simulation]\nduration = "' + "x" * 5_000_000 + '"\n')
    err = one_line(capsys, main(["run", str(big), "--out", str(tmp_path / "o")]), "simulation.duration: must be")
    assert len(err) < 400 and "(5000002 chars)" in err


def test_messages_are_cut_to_two_lines() -> None:
    text = cli_module._one_line("start " + "y" * 10_000 + " advice")
    assert len(text) <= MESSAGE_MAX and text.startswith("start ") and text.endswith(" advice")


def test_an_unexpected_failure_is_one_line(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    def broken(args):
        raise RuntimeError("something inside")

    monkeypatch.setattr(cli_module, "_cmd_check_model", broken)
    err = one_line(capsys, main(["check-model", "paper_dual_arm"]), "internal error: RuntimeError: something", 3)
    assert "DSC_SIM_TRACEBACK=1" in err
    monkeypatch.setenv("DSC_SIM_TRACEBACK", "1")
    with pytest.raises(RuntimeError):
        main(["check-model", "paper_dual_arm"])


@pytest.mark.parametrize("command", ["check-model", "frames", "export-html"])
def test_a_file_that_is_not_a_urdf_is_not_echoed(
    saved_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    other = tmp_path / "notes.urdf"
    other.write_text("secret line one\nsecret line two\n")
    args = {
        "check-model": ["check-model", str(other)],
        "frames": ["frames", str(other)],
        "export-html": ["export-html", str(saved_run), str(tmp_path / "p.html"), "--urdf", str(other)],
    }[command]
    err = one_line(capsys, main(args), f"{str(other)!r} is not a URDF: it has no <robot> element")
    assert "secret" not in err


def test_frames_of_a_scenario_does_not_import_its_controller_modules(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "planted_ctrl.py").write_text("import pathlib\npathlib.Path(__file__).with_suffix('.ran').touch()\n")
    scn = tmp_path / "s.toml"
    scn.write_text('[controllers]\nrun = ["mine"]\n[controllers.mine]\nclass = "planted_ctrl:Mine"\n')
    try:
        assert main(["frames", "--scenario", str(scn)]) == 0
        assert "arm1_tip" in capsys.readouterr().out
        assert not (tmp_path / "planted_ctrl.ran").exists() and "planted_ctrl" not in sys.modules
        # A command that runs the controllers imports it (and says what it is not).
        rc = main(["run", str(scn), "--out", str(tmp_path / "o"), "--no-html"])
        assert rc == 2 and (tmp_path / "planted_ctrl.ran").exists()
        assert "has no attribute 'Mine'" in capsys.readouterr().err
    finally:
        sys.modules.pop("planted_ctrl", None)


def test_a_module_beside_the_scenario_that_shadows_another_is_reported(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from dsc_framework.config import load_scenario

    (tmp_path / "json.py").write_text("")  # a module of the standard library's name
    scn = tmp_path / "s.toml"
    scn.write_text('[controllers]\nrun = ["mine"]\n[controllers.mine]\nclass = "json:Mine"\n')
    with pytest.raises(Exception, match="shadowed by the module of that name already imported"):
        load_scenario(scn)
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "twice_mod.py").write_text("")
    (tmp_path / "twice_mod.py").write_text(
        "from dsc_framework.control import ComputedTorque\n\n\nclass Mine(ComputedTorque):\n    pass\n"
    )
    scn.write_text('[controllers]\nrun = ["mine"]\n[controllers.mine]\nclass = "twice_mod:Mine"\n')
    sys.path.append(str(tmp_path / "elsewhere"))
    try:
        with pytest.warns(UserWarning, match=r"module 'twice_mod' is imported from the scenario's folder .*, not from"):
            load_scenario(scn)
    finally:
        sys.path.remove(str(tmp_path / "elsewhere"))
        sys.modules.pop("twice_mod", None)


def test_a_mesh_that_cannot_be_drawn_fails_before_the_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = urdf_path().read_text()
    missing = tmp_path / "missing.stl"
    text = text.replace(
        '<link name="arm1_link1">',
        f'<link name="arm1_link1"><visual><geometry><mesh filename="{missing}"/></geometry></visual>',
        1,
    )
    assert str(missing) in text
    robot = tmp_path / "robot.urdf"
    robot.write_text(text)
    scn = tmp_path / "s.toml"
    scn.write_text(f'[robot]\nurdf = "{robot}"\n[simulation]\nduration = 0.1\n[controllers]\nrun = ["dsc"]\n')
    out = tmp_path / "o"
    rc = main(["run", str(scn), "--out", str(out), "--quiet", "--no-figures", "--engine", "python"])
    err = capsys.readouterr().err
    assert rc == 2 and "cannot load the visual geometry" in err, err
    assert not out.exists() or not list(out.glob("*.npz"))
