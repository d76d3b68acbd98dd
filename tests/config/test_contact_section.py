"""The [contact] table: ContactPlant's defaults, every bad value refused in
one line naming the file, line and key, its values reaching the contact plant,
and a note when the plant load is not "contact"."""

from __future__ import annotations

import inspect
import subprocess
import sys
import warnings
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from dsc_framework import ConfigError
from dsc_framework.config import Scenario, load_scenario, prepare, run
from dsc_framework.config.contact import ContactSection, UnusedContactWarning
from dsc_framework.errors import SettingError
from dsc_framework.physics.contact import ContactPlant
from dsc_framework.simulation import contact_stepper
from dsc_framework.sweep import execute_run, load_sweep

CONTACT_RUN = (
    '[load]\nsafety = 1.5\n[simulation]\nplant_load = "contact"\nduration = {duration}\ncontact_step = {step}\n'
    '[controllers]\nrun = ["dsc"]\n'
)


def write(tmp_path: Path, text: str, name: str = "scn.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_the_defaults_are_the_contact_plants() -> None:
    params = inspect.signature(ContactPlant.__init__).parameters
    section = ContactSection()
    assert [f.name for f in fields(section)] == [
        "release_window",
        "solver",
        "tolerance",
        "max_iterations",
        "max_unconverged",
        "patch_radius",
        "patch_points",
        "baumgarte",
        "correction_speed",
    ]
    for f in fields(section):
        assert getattr(section, f.name) == params[f.name].default, f.name
    assert Scenario().contact == section and section.is_default()
    assert Scenario().to_dict()["contact"] == section.plant_settings()


@pytest.mark.parametrize(
    "key, value, match, valid",
    [
        ("release_window", "-0.01", "must be >= 0, got -0.01", "a number >= 0"),
        ("release_window", '"soon"', "must be a number >= 0, got 'soon'", "a number >= 0"),
        ("solver", '"lcp"', "unknown contact solver 'lcp'; valid: \\['admm', 'pgs'\\]", ["admm", "pgs"]),
        ("tolerance", "0", "must be > 0, got 0", "a number > 0"),
        ("tolerance", "nan", "must be a finite number, got nan", "a number > 0"),
        ("max_iterations", "0", "must be an integer >= 1 and <= 100000, got 0", "an integer >= 1 and <= 100000"),
        ("max_iterations", "10.5", "must be an integer >= 1 and <= 100000, got 10.5", "an integer >= 1 and <= 100000"),
        (
            "max_iterations",
            "1_000_000_000_000",
            "must be an integer >= 1 and <= 100000, got 1000000000000",
            "an integer >= 1 and <= 100000",
        ),
        ("max_unconverged", "0", "must be an integer >= 1 and <= 1000000, got 0", "an integer >= 1 and <= 1000000"),
        (
            "max_unconverged",
            "100_000_000_000_000_000_000",
            "must be an integer >= 1 and <= 1000000, got 100000000000000000000",
            "an integer >= 1 and <= 1000000",
        ),
        ("patch_radius", "-0.001", "must be >= 0, got -0.001", "a number >= 0"),
        ("patch_points", "2", "must be an integer >= 3 and <= 64, got 2", "an integer >= 3 and <= 64"),
        ("patch_points", "true", "must be an integer >= 3 and <= 64, got True", "an integer >= 3 and <= 64"),
        (
            "patch_points",
            "100_000_000",
            r"must be an integer >= 3 and <= 64, got 100000000 \(each contact step would solve a 600000000 x "
            r"600000000 Delassus system, 2.88e\+09 GB\)",
            "an integer >= 3 and <= 64",
        ),
        ("baumgarte", "0", "must be > 0 and <= 1, got 0", "a number > 0 and <= 1"),
        ("baumgarte", "1.5", "must be > 0 and <= 1, got 1.5", "a number > 0 and <= 1"),
        ("correction_speed", "0", "must be > 0, got 0", "a number > 0"),
    ],
)
def test_bad_values_name_the_file_line_and_key(tmp_path: Path, key: str, value: str, match: str, valid: object) -> None:
    path = write(tmp_path, f"[simulation]\nduration = 0.1\n\n[contact]\n{key} = {value}\n")
    with pytest.raises(ConfigError, match=f"contact.{key}: {match}") as info:
        load_scenario(path)
    e = info.value
    assert (e.path, e.line, e.key, e.valid) == (str(path), 5, f"contact.{key}", valid)
    assert str(e).startswith(f"{path}, line 5: ") and "\n" not in str(e)


def test_a_bad_value_is_one_line_from_the_cli(tmp_path: Path) -> None:
    path = write(tmp_path, "[contact]\nrelease_window = 0.05\nbaumgarte = 2\n")
    proc = subprocess.run(
        [sys.executable, "-m", "dsc_framework.cli", "run", str(path), "--out", str(tmp_path / "out"), "--quiet"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"dsc-sim: error: {path}, line 3: contact.baumgarte: must be > 0 and <= 1, got 2"
    ]
    assert not (tmp_path / "out").exists()


def test_python_sections_are_checked_too() -> None:
    with pytest.raises(SettingError, match="contact.patch_points: must be an integer >= 3") as info:
        Scenario().with_options(contact={"patch_points": 1})
    assert info.value.keypath == ("contact", "patch_points")
    with pytest.raises(SettingError, match="unknown key 'window' in \\[contact\\]"):
        Scenario().with_options(contact={"window": 0.0})


def test_every_setting_reaches_the_contact_plant(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    settings = {
        "release_window": 0.02,
        "solver": "pgs",
        "tolerance": 1e-6,
        "max_iterations": 300,
        "max_unconverged": 7,
        "patch_radius": 0.002,
        "patch_points": 4,
        "baumgarte": 0.5,
        "correction_speed": 0.02,
    }
    built: list[dict[str, object]] = []

    class Recording(ContactPlant):
        def __init__(self, *args: object, **kwargs: object) -> None:
            built.append(kwargs)
            super().__init__(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(contact_stepper, "ContactPlant", Recording)
    table = "".join(f"{k} = {v!r}\n".replace("'", '"') for k, v in settings.items())
    scn = load_scenario(write(tmp_path, CONTACT_RUN.format(duration=0.05, step=5e-4) + "[contact]\n" + table))
    run(prepare(scn), "dsc", engine="python")
    # A sweep over a scenario with the table runs it too (its keys are not axes).
    sweep = write(tmp_path, '[base]\nscenario = "scn.toml"\n[grid]\ncontroller = ["dsc"]\n', "sweep.toml")
    (spec,) = load_sweep(sweep).runs
    assert execute_run(scn, spec)["status"] == "ok"
    assert len(built) == 2
    for kwargs in built:
        assert {k: kwargs[k] for k in settings} == settings and kwargs["step"] == 5e-4


def test_every_setting_reaches_both_engines(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, native_module: object
) -> None:
    """A [contact] table of non-default values, run on the native engine: the
    compiled plant steps with exactly the Python plant's constants (each read
    back from it), and those are the table's."""
    table = (
        'release_window = 0.02\nsolver = "pgs"\ntolerance = 1e-6\nmax_iterations = 300\nmax_unconverged = 7\n'
        "patch_radius = 0.002\npatch_points = 4\nbaumgarte = 0.5\ncorrection_speed = 0.02\n"
    )
    steppers: list[contact_stepper.ContactStepper] = []
    made = contact_stepper.ContactStepper.__init__

    def recording(self: contact_stepper.ContactStepper, *args: object, **kwargs: object) -> None:
        made(self, *args, **kwargs)  # type: ignore[arg-type]
        steppers.append(self)

    monkeypatch.setattr(contact_stepper.ContactStepper, "__init__", recording)
    scn = load_scenario(write(tmp_path, CONTACT_RUN.format(duration=0.05, step=5e-4) + "[contact]\n" + table))
    run(prepare(scn), "dsc", engine="native")
    (stepper,) = steppers
    assert stepper.native is not None
    native, params = stepper.native.settings(), stepper.contact.parameters()
    expected = {
        "release_window": 0.02,
        "solvers": (1, 0),  # PGS first, ADMM the fallback
        "tolerance": 1e-6,
        "max_iterations": 300,
        "max_unconverged": 7,
        "baumgarte": 0.5,
        "correction_speed": 0.02,
        "step": 5e-4,
    }
    assert {k: native[k] for k in expected} == expected
    offsets = np.array(native["offsets"])
    assert offsets.shape == (4, 2) and np.allclose(np.linalg.norm(offsets, axis=1), 0.002)
    for name, value in vars(params).items():  # every constant, as the Python plant has it
        got = native[name]
        if value is None:
            assert got is None, name
        elif isinstance(value, np.ndarray):
            np.testing.assert_array_equal(np.reshape(got, value.shape), value, err_msg=name)
        else:
            assert got == (tuple(value) if isinstance(value, tuple) else value), name


@pytest.mark.filterwarnings("ignore::dsc_framework.errors.LoadEventWarning")  # a box released early settles
def test_release_window_zero_releases_the_load_at_the_grasp_start(tmp_path: Path) -> None:
    # The paper's scenario grasps at 2 s; with the DSC both contacts close
    # within 5 ms with safety 1.5 (docs/contact.md), so the default 50 ms window holds the box
    # on its support for a few ticks, and a window of 0 not at all.
    supported = {}
    for window in (0.05, 0.0):
        path = write(tmp_path, CONTACT_RUN.format(duration=2.02, step=1e-4) + f"[contact]\nrelease_window = {window}\n")
        res = run(prepare(load_scenario(path)), "dsc", engine="python")
        k0 = int(np.flatnonzero(res.grasp_active)[0])
        supported[window] = res.signals["load_supported"][k0 + 1 :]
    assert supported[0.05][0] and not supported[0.05][-1]
    assert not supported[0.0].any()


def test_a_contact_table_without_the_contact_plant_warns_once(tmp_path: Path) -> None:
    path = write(tmp_path, '[simulation]\nduration = 0.01\nplant_load = "actual"\n\n[contact]\nrelease_window = 0.0\n')
    scn = load_scenario(path)
    with pytest.warns(UnusedContactWarning, match=f"^{path}, line 5: \\[contact\\] is used only with plant_load"):
        prepare(scn)
    with warnings.catch_warnings():  # as the CLI's --plant-load contact runs it: no note
        warnings.simplefilter("error", UnusedContactWarning)
        prepare(scn.with_options(simulation={"plant_load": "contact"}))
        empty = '[simulation]\nduration = 0.01\nplant_load = "actual"\n[contact]\n'
        prepare(load_scenario(write(tmp_path, empty, "empty.toml")))
        default_plant = "[simulation]\nduration = 0.01\n[contact]\nrelease_window = 0.0\n"  # the contact plant
        prepare(load_scenario(write(tmp_path, default_plant, "default.toml")))


@pytest.mark.parametrize(
    ("simulation", "match", "valid"),
    [
        ({"contact_step": 2e-4, "contact_stick_step": 3e-4}, "not a whole multiple of the contact step", "2e-4"),
        ({"contact_step": 2e-4, "contact_stick_step": 1e-4}, "not a whole multiple of the contact step", "2e-4"),
        ({"contact_stick_step": 2e-3}, "longer than the control period", "0.001"),
        ({"contact_stick_step": "fast"}, "a step \\[s\\] or 'auto'", "'auto'"),
        ({"contact_stick_step": -1e-3}, "contact_stick_step", None),
    ],
)
def test_a_bad_stick_step_is_refused(simulation, match, valid) -> None:
    """``[simulation] contact_stick_step``: a SettingError naming the key, the value and what is valid."""
    with pytest.raises(SettingError, match=match) as err:
        Scenario().with_options(simulation=simulation)
    assert err.value.keypath == ("simulation", "contact_stick_step")
    assert err.value.value == simulation["contact_stick_step"]
    if valid is not None:
        assert valid.replace("2e-4", "0.0002") in str(err.value.valid)


def test_the_stick_step_reaches_the_plant(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """None (the default): no stick step; "auto": 1 ms on the paper's robot
    held at the grasp (its held damping rate 152 /s) at 0.5 ms steps (2 of
    them); a number as given; without a contact step, a number rounded down to
    a whole number of the chosen one (0.2 ms). The runs end 10 ms after the grasp."""
    steppers: list[contact_stepper.ContactStepper] = []
    made = contact_stepper.ContactStepper.__init__

    def recording(self: contact_stepper.ContactStepper, *args: object, **kwargs: object) -> None:
        made(self, *args, **kwargs)  # type: ignore[arg-type]
        steppers.append(self)

    monkeypatch.setattr(contact_stepper.ContactStepper, "__init__", recording)
    for line, step, stick in (
        ("", 5e-4, 5e-4),
        ('contact_stick_step = "auto"\n', 5e-4, 1e-3),
        ("contact_stick_step = 1e-3\n", 5e-4, 1e-3),
    ):
        text = CONTACT_RUN.format(duration=2.01, step=5e-4).replace("[controllers]", line + "[controllers]")
        run(prepare(load_scenario(write(tmp_path, text))), "dsc", engine="native")
        assert (steppers[-1].contact.step, steppers[-1].contact.stick_step) == pytest.approx((step, stick))
    scn = Scenario().with_options(simulation={"duration": 2.01, "contact_stick_step": 7e-4})
    run(prepare(scn), "dsc", engine="native")
    assert steppers[-1].contact.step == pytest.approx(2e-4)
    assert steppers[-1].contact.stick_step == pytest.approx(6e-4)
