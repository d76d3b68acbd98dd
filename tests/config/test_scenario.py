"""Scenario files: the paper's example equals the built-in default; every bad
setting is refused before anything runs, naming the file, line and setting;
the [plant] and [controllers] sections; the memory and time bounds."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dsc_framework import ConfigError
from dsc_framework.cli import RUN_INITIAL
from dsc_framework.config import (
    INITIAL_MODES,
    ControllersSection,
    LongRunWarning,
    PlantSection,
    Scenario,
    SimulationSection,
    load_scenario,
    prepare,
    run,
)
from dsc_framework.config.budget import check_budget, contact_steps_per_period, estimate_bytes
from dsc_framework.control import make_controller
from dsc_framework.errors import SettingError
from dsc_framework.results import metrics as mt
from dsc_framework.sweep import execute_run, load_sweep

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def write(tmp_path: Path, text: str, name: str = "scn.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_paper_example_is_the_default() -> None:
    scn = load_scenario(EXAMPLES / "paper.toml")
    default = Scenario()
    for key, value in default.to_dict().items():
        if key in ("source", "controllers"):
            continue
        assert scn.to_dict()[key] == value, key
    assert scn.controllers.run == default.controllers.run
    # The example's gains are the controllers' defaults, written out.
    assert scn.controllers.spec("dsc") == ("dsc", {"c1": 50.0, "c2": 50.0, "tau_f": 0.005, "discretization": "euler"})


def test_constructing_a_scenario_reads_no_file() -> None:
    # A robot that does not exist is only found out when it is built.
    scn = Scenario().with_options(robot={"urdf": "/nowhere/robot.urdf"})
    assert scn.robot.urdf == "/nowhere/robot.urdf"
    with pytest.raises(ConfigError, match="neither a shipped URDF") as err:
        prepare(scn)
    assert err.value.key == "robot.urdf" and err.value.value == "/nowhere/robot.urdf"


def test_relative_urdf_path_resolves_against_the_file(tmp_path: Path) -> None:
    from dsc_framework import urdf_path

    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "r.urdf").write_text(urdf_path().read_text())
    scn = load_scenario(write(tmp_path, '[robot]\nurdf = "robots/r.urdf"\n'))
    assert Path(scn.robot.urdf) == (tmp_path / "robots" / "r.urdf").resolve()


@pytest.mark.parametrize(
    "text, match, line",
    [
        ("[simulation]\nduration = 4.0\ncontrol_rate = = 3\n", "malformed TOML", 3),
        (
            '[controllers]\nrun = ["dsc", "pid"]\n',
            r"controllers.run: unknown controller 'pid'; "
            r"valid controllers: \['adaptive', 'ctc', 'dsc', 'rbf_dsc', 'smc'\]",
            2,
        ),
        ("[controllers.dsc]\nc1 = -50\n", "controller 'dsc': gain c1 must be finite and > 0", 2),
        ('[controllers.dsc]\nc1 = "50"\n', "controllers.dsc.c1: must be a number, got '50'", 2),
        ("[controllers.dsc]\n\ntau_f = 0.0\n", "gain tau_f must be finite and > 0", 3),
        ("[controllers.smc]\nlambda = 10\n", "unknown gain\\(s\\) \\['lambda'\\]", 2),
        ('[controllers.fast]\nclass = "pid"\n', r"controllers.fast.class: unknown controller 'pid'", 2),
        ('[controllers]\nrun = ["fast"]\n', r"unknown controller 'fast'; .*or a \[controllers.fast\] table", 2),
        ("[simulation]\nduration = 1.0005\n", "does not divide the duration", 2),
        ("[simulation]\n\ncontrol_rate = nan\n", "simulation.control_rate: must be a finite number", 3),
        ('[simulation]\nduration = "4"\n', "simulation.duration: must be a number > 0, got '4'", 2),
        ("[simulation]\nsubsteps = 0\n", "simulation.substeps: must be an integer >= 1", 2),
        ('[simulation]\nplant_load = "measured"\n', "unknown plant load mode 'measured'", 2),
        ('[reference]\n\npath = "circle"\n', "unknown path 'circle'", 3),
        ("[reference]\nspeed = 3\n", "unknown key 'speed' in \\[reference\\]", 2),
        ("[load]\nmu = -0.35\n", "load.mu: must be > 0", 2),
        ('[load]\nmass = "1"\n', "load.mass: must be a number > 0, got '1'", 2),
        ("[load]\nsafety = 0\n", "load.safety: must be > 0", 2),
        ('[robot]\nurdf = "missing.urdf"\n', "neither a shipped URDF", 2),
        ('[disturbance]\nkind = "wind"\n', "unknown disturbance kind 'wind'", 2),
        ('[disturbance]\nkind = "multisine"\nscale = -1\n', "scale must be >= 0", 3),
        ('[disturbance]\nkind = "noise"\nrms = 1\ncolour = "pink"\n', "bad options for disturbance 'noise'", 4),
        ('[robots]\nurdf = "x"\n', "unknown section 'robots'", 1),
        ("[metrics]\ntransient = -1\n", "metrics.transient: must be >= 0", 2),
        ("[plant]\nlink_mass_factor = 0\n", "plant.link_mass_factor: must be > 0", 2),
        ("[plant]\nlink_mass = 1.3\n", "unknown key 'link_mass' in \\[plant\\]", 2),
        (
            "[plant]\nlink_mass_factor = { arm1_link9 = 1.3 }\n",
            "plant.link_mass_factor: unknown link 'arm1_link9'; valid links: '\\*', 'arm1_link1'",
            2,
        ),
        ("[plant]\nload_mu_factor = -1\n", "plant.load_mu_factor: must be > 0", 2),
    ],
)
def test_bad_scenarios(tmp_path: Path, text: str, match: str, line: int) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError, match=match) as info:
        prepare(load_scenario(path))
    assert info.value.path == str(path)
    assert info.value.line == line, str(info.value)
    assert str(info.value).startswith(f"{path}, line {line}: ")


def test_errors_carry_their_data(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        load_scenario(write(tmp_path, "[simulation]\n\nsubsteps = 2.5\n"))
    e = info.value
    assert (e.line, e.key, e.value, e.valid) == (3, "simulation.substeps", 2.5, "an integer >= 1")
    with pytest.raises(ConfigError) as info:
        load_scenario(write(tmp_path, '[reference]\ninitial = "somewhere"\n'))
    assert info.value.key == "reference.initial" and info.value.valid == list(INITIAL_MODES)


def test_a_binary_file_is_one_line_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "scn.toml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe")
    with pytest.raises(ConfigError, match="not a UTF-8 text file") as info:
        load_scenario(path)
    assert info.value.path == str(path) and "\n" not in str(info.value)
    proc = subprocess.run(
        [sys.executable, "-m", "dsc_framework.cli", "run", str(path), "--quiet"], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [f"dsc-sim: error: {info.value}"]


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="scenario file not found"):
        load_scenario(tmp_path / "nope.toml")


def test_python_settings_are_validated_too() -> None:
    with pytest.raises(SettingError, match="reference.initial: unknown initial state 'somewhere'"):
        Scenario().with_options(reference={"initial": "somewhere"})
    with pytest.raises(SettingError, match="controllers.run: needs at least one") as err:
        ControllersSection(run=())
    assert err.value.keypath == ("controllers", "run")
    with pytest.raises(SettingError, match="unknown key 'duratoin' in \\[simulation\\]"):
        Scenario().with_options(simulation={"duratoin": 1.0})


def test_run_offers_every_initial_mode() -> None:
    assert RUN_INITIAL == list(INITIAL_MODES)
    proc = subprocess.run(
        [sys.executable, "-m", "dsc_framework.cli", "run", "--help"], capture_output=True, text=True, check=True
    )
    assert "at-rest" in proc.stdout


# ---------------------------------------------------------------------- [controllers]
def test_a_second_configuration_of_a_builtin_controller(tmp_path: Path) -> None:
    text = (
        '[simulation]\nduration = 0.3\n[controllers]\nrun = ["dsc", "dsc_fast"]\n'
        '[controllers.dsc_fast]\nclass = "dsc"\nc1 = 100.0\nc2 = 100.0\n'
    )
    scn = load_scenario(write(tmp_path, text))
    # a paper file: the table's class starts from the paper's gains, the file's on top
    assert scn.controllers.spec("dsc_fast") == (
        "dsc",
        {"c1": 100.0, "c2": 100.0, "tau_f": 0.005, "discretization": "euler"},
    )
    prepared = prepare(scn)
    slow, fast = run(prepared, "dsc"), run(prepared, "dsc_fast")
    assert not np.array_equal(slow.tau, fast.tau)
    # The same controller built by hand and passed as an instance gives the same run.
    by_hand = make_controller("dsc", prepared.model, 1e-3, c1=100.0, c2=100.0)
    same = run(prepared, by_hand)
    assert np.array_equal(same.tau, fast.tau) and np.array_equal(same.q, fast.q)


def test_a_module_class_spec_is_passed_on(tmp_path: Path) -> None:
    # make_controller resolves "module:Class" specs; the structure is checked here.
    path = write(tmp_path, '[controllers]\nrun = ["mine"]\n[controllers.mine]\nclass = "my_ctrl:MyLaw"\nk = 3\n')
    scn = Scenario().with_options(controllers={"run": ("mine",), "settings": {"mine": {"class": "my_ctrl:MyLaw"}}})
    assert scn.controllers.spec("mine") == ("my_ctrl:MyLaw", {})
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert info.value.path == str(path) and info.value.message.startswith("controller 'mine': ")


# ---------------------------------------------------------------------- [plant]
def test_plant_mismatch_in_a_scenario_equals_the_sweeps_run(tmp_path: Path) -> None:
    base = '[simulation]\nduration = 0.5\n[controllers]\nrun = ["dsc"]\n'
    nominal_scn = load_scenario(write(tmp_path, base))
    heavy_scn = load_scenario(write(tmp_path, base + "[plant]\nlink_mass_factor = 1.3\n", "heavy.toml"))
    assert heavy_scn.plant.link_mass_factor == 1.3
    nominal = run(prepare(nominal_scn), "dsc")
    heavy = run(prepare(heavy_scn), "dsc")
    assert not np.array_equal(nominal.q, heavy.q)
    # The sweep's run of the same perturbation, on the nominal scenario.
    sweep_file = '[base]\nscenario = "scn.toml"\n[grid]\ncontroller = ["dsc"]\nlink_mass_factor = [1.3]\n'
    (spec,) = load_sweep(write(tmp_path, sweep_file, "sweep.toml")).runs
    assert set(spec.perturbation.link_mass_factor.values()) == {1.3} and len(spec.perturbation.link_mass_factor) == 4
    row = execute_run(nominal_scn, spec)
    assert row["status"] == "ok"
    assert row["max_tip_error_m"] == repr(mt.max_tip_error(heavy))
    assert row["max_tip_error_m"] != repr(mt.max_tip_error(nominal))
    # ... and the Python call with the same section.
    again = run(prepare(nominal_scn), "dsc", plant=PlantSection(link_mass_factor=1.3))
    assert np.array_equal(again.q, heavy.q) and np.array_equal(again.tau, heavy.tau)


@pytest.mark.filterwarnings("ignore::dsc_framework.config.ReferenceLimitWarning")  # the joint sinusoid
def test_plant_load_factors_need_a_load(tmp_path: Path) -> None:
    text = (
        '[reference]\nkind = "joint"\namplitude = [0.1, 0.1, 0.1, 0.1]\nfrequency = 1.0\n[simulation]\nduration = 0.1\n'
    )
    path = write(tmp_path, text + "[plant]\nload_mass_factor = 1.2\n")
    with pytest.raises(ConfigError, match="plant: load_mass_factor needs a load") as info:
        run(prepare(load_scenario(path)), "dsc")
    assert info.value.line == 8


# ---------------------------------------------------------------------- memory and time
def test_a_run_too_large_for_the_memory_is_refused_before_it_starts(tmp_path: Path) -> None:
    path = write(tmp_path, "[simulation]\ncontrol_rate = 1e9\n")
    with pytest.raises(ConfigError, match=r"the run needs about .* GB of arrays") as info:
        prepare(load_scenario(path))
    e = info.value
    assert e.path == str(path) and e.line == 1 and e.key == "simulation.duration" and "\n" not in str(e)
    assert e.value == {"duration": 4.0, "control_rate": 1e9}
    # With room for exactly the paper's 4001 ticks: 1 kHz fits, 1.01 kHz does not, and the
    # message names the largest rate and duration that fit.
    model = prepare(Scenario(simulation=SimulationSection(duration=0.01))).model
    memory = 4 * estimate_bytes(4001, model.nq, model.nv, 2, 1, contact_steps_per_period(Scenario()))
    check_budget(Scenario(), model, 2, memory=memory)
    faster = Scenario(simulation=SimulationSection(control_rate=1010.0, duration=4.0))
    with pytest.raises(ConfigError, match="the highest control rate is 1000 Hz") as info:
        check_budget(faster, model, 2, memory=memory)
    assert "at 1010 Hz the longest duration that fits is 3.96 s" in info.value.message


def test_cli_overrides_too_large_give_one_line(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "dsc_framework.cli", "run", "--duration", "1e6", "--out", str(tmp_path), "--quiet"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dsc-sim: error: the run needs about"), proc.stderr


def test_a_long_run_warns() -> None:
    scn = Scenario(simulation=SimulationSection(duration=4.0, substeps=2000))
    model = prepare(Scenario(simulation=SimulationSection(duration=0.01))).model
    with pytest.warns(LongRunWarning, match="the run will take about"):
        seconds = check_budget(scn, model, 2, memory=10**15)
    assert seconds > 180


# ---------------------------------------------------------------------- hostile settings
def test_a_reference_that_is_not_finite_is_refused_at_its_first_tick_and_joint(tmp_path: Path) -> None:
    text = (Path(__file__).resolve().parents[2] / "examples" / "paper_as_task.toml").read_text()
    path = write(
        tmp_path, text.replace("rate = 10.0 }]", "rate = 1e300 }]").replace("duration = 4.0", "duration = 0.1")
    )
    with pytest.raises(
        ConfigError, match=r"the reference's a is not finite \(nan\) at tick 0 \(t = 0 s\), joint 'arm1_joint1'"
    ):
        prepare(load_scenario(path))
    joint = write(tmp_path, '[reference]\nkind = "joint"\namplitude = 1e300\nfrequency = 1e300\n', "joint.toml")
    with pytest.raises(ConfigError, match=r"the reference's v is not finite \(inf\) at tick 0"):
        prepare(load_scenario(joint))


def test_a_contact_step_too_small_for_the_memory_is_refused_with_the_estimate() -> None:
    scn = Scenario(simulation=SimulationSection(duration=2.0, plant_load="contact", contact_step=1e-9))
    model = prepare(Scenario(simulation=SimulationSection(duration=0.01))).model
    assert contact_steps_per_period(scn) == 1_000_000
    with pytest.raises(
        ConfigError, match=r"the run needs about 64 GB of arrays \(2001 ticks x .* bytes \(1000000 contact steps"
    ):
        check_budget(scn, model, 2, memory=16 * 10**9)
    with pytest.raises(ConfigError, match=r"or a contact_step of at least 1.6e-08 s"):
        check_budget(scn, model, 2, memory=16 * 10**9)


def test_a_run_that_fits_no_period_gives_no_negative_advice() -> None:
    model = prepare(Scenario(simulation=SimulationSection(duration=0.01))).model
    scn = Scenario(simulation=SimulationSection(duration=1.0, plant_load="actual"))
    with pytest.raises(ConfigError, match="even one control period does not fit") as info:
        check_budget(scn, model, 2, memory=1000)
    assert "-0." not in info.value.message and info.value.valid == "at most 0 control periods"


def test_run_accepts_a_controller_class() -> None:
    from dsc_framework.control import ComputedTorque, DynamicSurface

    scn = Scenario(simulation=SimulationSection(duration=0.05, plant_load="actual"))
    scn = scn.with_options(controllers={"settings": {"dsc": {"c1": 7.0}}})
    prepared = prepare(scn)
    res = run(prepared, DynamicSurface)  # the scenario's gains for its class
    assert res.meta["gains"]["c1"] == 7.0 and res.t.size == 51
    assert run(prepared, ComputedTorque).meta["gains"] == make_controller("ctc", prepared.model, 1e-3).describe()
    with pytest.raises(SettingError, match="must be a controller name, a Controller subclass or instance, got 3"):
        run(prepared, 3)  # type: ignore[arg-type]


def test_the_load_size_along_the_normal_is_the_width(tmp_path: Path) -> None:
    """``[load] size[0]`` is the distance between the faces the tips touch: the
    width is its one source. A size[0] that differs is refused, naming both
    values and the setting's line; one that agrees (or an empty size) is used."""
    path = write(tmp_path, "[load]\nwidth = 0.25\nsize = [0.26, 0.1, 0.1]\n")
    with pytest.raises(
        ConfigError, match=r"size\[0\] = 0.26 m must be the load's width 0.25 m \(\[load\] width\)"
    ) as e:
        prepare(load_scenario(path))
    assert e.value.line == 3 and e.value.key == "load.size" and e.value.value == [0.26, 0.1, 0.1]
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match=r"width 0.25 m \(the paper's d1\)"):
        prepare(Scenario().with_options(load={"width": None, "size": (0.2, 0.1, 0.1)}))
    assert prepare(Scenario().with_options(load={"size": (0.25, 0.12, 0.08)})).grasp.size == (0.25, 0.12, 0.08)
    assert prepare(Scenario()).grasp.size == (0.25, 0.1, 0.1)
