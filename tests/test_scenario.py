"""Scenario files: the paper's example equals the built-in default; every bad
setting is refused before anything runs, naming the file and line."""

from pathlib import Path

import pytest

from dsc_framework import ConfigError
from dsc_framework.config.scenario import Scenario, load_scenario

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "scn.toml"
    p.write_text(text)
    return p


def test_paper_example_is_the_default() -> None:
    scn = load_scenario(EXAMPLES / "paper.toml")
    default = Scenario()
    for key, value in default.to_dict().items():
        if key in ("source", "gains"):
            continue
        assert scn.to_dict()[key] == value, key
    # The example's gains are the controllers' defaults, written out.
    assert scn.gains["dsc"] == {"c1": 50.0, "c2": 50.0, "tau_f": 0.005, "discretization": "euler"}


def test_relative_urdf_path_resolves_against_the_file(tmp_path: Path) -> None:
    from dsc_framework import urdf_path

    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "r.urdf").write_text(urdf_path().read_text())
    scn = load_scenario(write(tmp_path, '[robot]\nurdf = "robots/r.urdf"\n'))
    assert Path(scn.robot) == (tmp_path / "robots" / "r.urdf").resolve()


@pytest.mark.parametrize(
    "text, match, line",
    [
        ("[simulation]\nduration = 4.0\ncontrol_rate = = 3\n", "malformed TOML", 3),
        (
            '[controllers]\nrun = ["dsc", "pid"]\n',
            "unknown controller 'pid'; valid controllers: \\['dsc', 'smc', 'ctc'\\]",
            2,
        ),
        ("[controllers.dsc]\nc1 = -50\n", "controller 'dsc': gain c1 must be finite and > 0", 2),
        ("[controllers.dsc]\n\ntau_f = 0.0\n", "tau_f must be a finite number > 0", 3),
        ("[controllers.smc]\nlambda = 10\n", "unknown gain\\(s\\) \\['lambda'\\]", 2),
        ("[simulation]\nduration = 1.0005\n", "does not divide the duration", 2),
        ("[simulation]\n\ncontrol_rate = nan\n", "control_rate: must be a finite number", 3),
        ('[simulation]\nduration = "4"\n', "duration: must be a finite number", 2),
        ("[simulation]\nsubsteps = 0\n", "substeps: must be an integer >= 1", 2),
        ('[simulation]\nplant_load = "measured"\n', "unknown plant load mode 'measured'", 2),
        ('[reference]\n\npath = "circle"\n', "unknown path 'circle'", 3),
        ("[reference]\nspeed = 3\n", "unknown key 'speed' in \\[reference\\]", 2),
        ("[load]\nmu = -0.35\n", "load_mu: must be > 0", 2),
        ("[load]\nsafety = 0.5\n", "load_safety: must be >= 1", 2),
        ('[robot]\nurdf = "missing.urdf"\n', "neither a shipped URDF", 2),
        ('[disturbance]\nkind = "wind"\n', "unknown disturbance kind 'wind'", 2),
        ('[disturbance]\nkind = "multisine"\nscale = -1\n', "scale must be >= 0", 3),
        ('[disturbance]\nkind = "noise"\nrms = 1\ncolour = "pink"\n', "bad options for disturbance 'noise'", 4),
        ('[robots]\nurdf = "x"\n', "unknown section 'robots'", 1),
        ("[metrics]\ntransient = -1\n", "transient: must be >= 0", 2),
    ],
)
def test_bad_scenarios(tmp_path: Path, text: str, match: str, line: int) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError, match=match) as info:
        load_scenario(path)
    assert str(path) in str(info.value)
    assert info.value.line == line, str(info.value)
    assert f"line {line}" in str(info.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="scenario file not found"):
        load_scenario(tmp_path / "nope.toml")


def test_python_settings_are_validated_too() -> None:
    with pytest.raises(ConfigError, match="initial: unknown initial state 'somewhere'"):
        Scenario(initial="somewhere")
    with pytest.raises(ConfigError, match="controllers: needs at least one"):
        Scenario(controllers=())
