"""The open controller registry: every kind of spec, entry points, and the
one-line errors of specs, modules and gains that do not work; the tutorial's
controller in a file outside the package, run by ``dsc-sim run`` and in sweeps
on the local and Dask executors."""

import importlib.metadata
import importlib.util
import itertools
import json
import multiprocessing
import re
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from dsc_framework import InputError, NameNotFound, RobotModel, urdf_path
from dsc_framework.control import (
    BUILTIN,
    CONTROLLERS,
    ENTRY_POINT_GROUP,
    ComputedTorque,
    Controller,
    DynamicSurface,
    controller_spec,
    make_controller,
)

DT = 1e-3
_count = itertools.count()

MY_CONTROLLER = """
import numpy as np
from dsc_framework.control import Controller, positive_gain


class MyController(Controller):
    name = "mine"

    def __init__(self, model, dt, kp=100.0, kd=20.0):
        super().__init__(model, dt)
        self.kp = positive_gain("kp", kp, model.nv)
        self.kd = positive_gain("kd", kd, model.nv)

    def outer_law(self, q, v, q_ref, v_ref, a_ref):
        return a_ref - self.kd * (v - v_ref) - self.kp * self.error(q, q_ref)


def not_a_class():
    return 1
"""


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(urdf_path())


def _module(folder: Path, text: str = MY_CONTROLLER) -> str:
    """A uniquely named module file in ``folder`` (imports are cached by name)."""
    name = f"user_controller_{next(_count)}"
    (folder / f"{name}.py").write_text(textwrap.dedent(text))
    return name


def test_built_in_names(robot: RobotModel) -> None:
    assert list(BUILTIN) == ["dsc", "smc", "ctc", "adaptive", "rbf_dsc"]
    for name in BUILTIN:
        ctrl = make_controller(name, robot, DT)
        assert ctrl.name == name and isinstance(ctrl, CONTROLLERS[name])


def test_module_class_from_the_search_dir(robot: RobotModel, tmp_path: Path) -> None:
    mod = _module(tmp_path)
    ctrl = make_controller(f"{mod}:MyController", robot, DT, search_dir=tmp_path, kp=50)
    assert type(ctrl).__name__ == "MyController" and ctrl.kp.tolist() == [50.0] * 4
    assert ctrl.describe() == {"name": "mine", "dt": DT, "kp": 50, "kd": 20.0}
    assert type(ctrl).compiled_inverse_dynamics  # an outer law only: the compiled inverse dynamics applies
    assert controller_spec(type(ctrl)) == f"{mod}:MyController"


def test_module_class_from_sys_path(robot: RobotModel, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    mod = _module(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert make_controller(f"{mod}:MyController", robot, DT).kd.tolist() == [20.0] * 4


def test_class_and_instance_specs(robot: RobotModel) -> None:
    assert isinstance(make_controller(ComputedTorque, robot, DT, kp=10), ComputedTorque)
    ctrl = DynamicSurface(robot, DT)
    assert make_controller(ctrl, robot, DT) is ctrl
    with pytest.raises(InputError, match=r"takes no gains here, got \['c1'\]"):
        make_controller(ctrl, robot, DT, c1=3)
    with pytest.raises(InputError, match=r"has dt = 0.001 s; the run's control period is 0.002 s"):
        make_controller(ctrl, robot, 2e-3)
    other = RobotModel.from_urdf(urdf_path()).copy()
    assert make_controller(ctrl, other, DT) is ctrl  # another model of the same size is fine


def test_instance_for_another_robot(robot: RobotModel, spatial_arm: RobotModel) -> None:
    with pytest.raises(InputError, match=r"built for nq = 4, nv = 4; the robot has nq = 4, nv = 3"):
        make_controller(DynamicSurface(robot, DT), spatial_arm, DT)


def test_unresolved_spec_says_what_was_tried(robot: RobotModel, tmp_path: Path) -> None:
    with pytest.raises(InputError) as err:
        make_controller("no_such_module_xyz:Thing", robot, DT, search_dir=tmp_path)
    msg = str(err.value)
    assert "\n" not in msg
    assert f"no module 'no_such_module_xyz' in {tmp_path} or sys.path" in msg
    assert "registry names: ['dsc', 'smc', 'ctc', 'adaptive', 'rbf_dsc'" in msg
    mod = _module(tmp_path)
    with pytest.raises(InputError, match=rf"module '{mod}' \(.*{mod}\.py\) has no attribute 'Missing'; "
                       r"its Controller classes: \['Controller', 'MyController'\]"):  # fmt: skip
        make_controller(f"{mod}:Missing", robot, DT, search_dir=tmp_path)
    with pytest.raises(NameNotFound, match=r"unknown controller 'pid'; valid controllers: 'dsc', 'smc'"):
        make_controller("pid", robot, DT)
    with pytest.raises(InputError, match=r"controller spec ':X' must be 'module:Class'"):
        make_controller(":X", robot, DT)
    with pytest.raises(InputError, match=r"controller spec must be a name, 'module:Class'"):
        make_controller(3, robot, DT)


@pytest.mark.parametrize(
    "text, match",
    [
        ("x = 1\ny = 1 / 0\n", r"ZeroDivisionError: division by zero \(.*\.py:2\)"),
        ("def f(:\n", r"SyntaxError: invalid syntax \(.*\.py:1\)"),
        (
            "import not_installed_pkg_xyz\n",
            r"ModuleNotFoundError: No module named 'not_installed_pkg_xyz' \(.*\.py:1\)",
        ),
    ],
)
def test_failing_module_in_one_line(robot: RobotModel, tmp_path: Path, text: str, match: str) -> None:
    mod = _module(tmp_path, text)
    with pytest.raises(InputError, match=rf"controller '{mod}:C': importing its module failed: {match}") as err:
        make_controller(f"{mod}:C", robot, DT, search_dir=tmp_path)
    assert "\n" not in str(err.value)


def test_not_a_controller(robot: RobotModel, tmp_path: Path) -> None:
    mod = _module(tmp_path)
    with pytest.raises(
        InputError, match=rf"controller '{mod}:not_a_class' is not a Controller subclass \(got function"
    ):
        make_controller(f"{mod}:not_a_class", robot, DT, search_dir=tmp_path)
    with pytest.raises(InputError, match="is not a Controller subclass"):
        make_controller(dict, robot, DT)


def test_shadowed_module_is_refused(robot: RobotModel, tmp_path: Path) -> None:
    (tmp_path / "json.py").write_text("x = 1\n")  # json is already imported from the standard library
    with pytest.raises(
        InputError, match=r"module 'json' in .* is shadowed by the module of that name already imported"
    ):
        make_controller("json:X", robot, DT, search_dir=tmp_path)


def test_unknown_gains_list_the_valid_ones(robot: RobotModel) -> None:
    with pytest.raises(InputError, match=r"unknown gain\(s\) \['k'\] for controller 'adaptive'; "
                       r"valid gains: \['lam', 'kd', 'gamma'\]"):  # fmt: skip
        make_controller("adaptive", robot, DT, k=3)
    # A subclass whose **kwargs go to its parent: the parent's gains are valid too.
    with pytest.raises(InputError, match=r"valid gains: \['gamma', 'sigma', 'nodes', 'span', 'width', 'c1', 'c2'"):
        make_controller("rbf_dsc", robot, DT, c3=1)


@pytest.mark.parametrize("name, gain", [("dsc", "c1"), ("smc", "phi"), ("adaptive", "gamma"), ("rbf_dsc", "c2")])
def test_gains_given_as_strings_are_refused(robot: RobotModel, name: str, gain: str) -> None:
    with pytest.raises(InputError, match=rf"gain {gain} .*must be a number or .*, got '50'") as err:
        make_controller(name, robot, DT, **{gain: "50"})
    assert err.value.key == gain and err.value.value == "50"


def test_user_gains_given_as_strings_are_refused(robot: RobotModel, tmp_path: Path) -> None:
    mod = _module(tmp_path)
    with pytest.raises(
        InputError, match=r"gain kp of controller 'mine' must be a number or a list of numbers, got '100'"
    ):
        make_controller(f"{mod}:MyController", robot, DT, search_dir=tmp_path, kp="100")
    with pytest.raises(InputError, match=r"gain kd of controller 'mine' must be a number"):
        make_controller(f"{mod}:MyController", robot, DT, search_dir=tmp_path, kd=[1, "2", 3, 4])


@pytest.mark.parametrize("name", ["adaptive", "rbf_dsc"])
def test_negative_gamma(robot: RobotModel, name: str) -> None:
    with pytest.raises(InputError, match="gamma must be .*>= 0") as err:
        make_controller(name, robot, DT, gamma=-0.1)
    assert "\n" not in str(err.value)


#: Settings that are not per-joint gains (structure of the network; one
#: adaptation gain for all the parameters of Slotine-Li's law).
NOT_PER_JOINT = {("adaptive", "gamma"), ("rbf_dsc", "nodes"), ("rbf_dsc", "span"), ("rbf_dsc", "width")}


@pytest.mark.parametrize("name", list(BUILTIN))
def test_every_gain_takes_one_number_per_joint(robot: RobotModel, name: str) -> None:
    cls = BUILTIN[name]
    numeric = [k for k, v in cls.defaults.items() if isinstance(v, float) and (name, k) not in NOT_PER_JOINT]
    assert numeric
    for key in numeric:
        per_joint = [cls.defaults[key] * f for f in (1.0, 1.1, 1.2, 1.3)]
        ctrl = make_controller(name, robot, DT, **{key: per_joint})
        assert ctrl.describe()[key] == per_joint
        with pytest.raises(InputError, match=rf"gain {key} must be a number or 4 numbers"):
            make_controller(name, robot, DT, **{key: per_joint[:3]})


def _fake_entry_points(value: str):
    real = importlib.metadata.entry_points

    def entry_points(**kw):
        if kw.get("group") == ENTRY_POINT_GROUP:
            return [
                importlib.metadata.EntryPoint("mine", value, ENTRY_POINT_GROUP),
                importlib.metadata.EntryPoint("dsc", value, ENTRY_POINT_GROUP),  # a built-in name: ignored
            ]
        return real(**kw)

    return entry_points


def test_entry_points_register_controllers(robot: RobotModel, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    mod = _module(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(importlib.metadata, "entry_points", _fake_entry_points(f"{mod}:MyController"))
    CONTROLLERS.refresh()
    try:
        assert "mine" in CONTROLLERS and list(CONTROLLERS)[-1] == "mine" and len(CONTROLLERS) == 6
        assert type(make_controller("mine", robot, DT)).__name__ == "MyController"
        assert make_controller("dsc", robot, DT).__class__ is DynamicSurface
    finally:
        monkeypatch.undo()
        CONTROLLERS.refresh()
    assert "mine" not in CONTROLLERS


def test_classes_without_an_importable_name(robot: RobotModel) -> None:
    class Local(ComputedTorque):
        pass

    with pytest.raises(InputError, match=r"has no importable name, so sweep worker processes cannot rebuild it"):
        controller_spec(Local)
    with pytest.raises(InputError, match=r"controller '__main__:MyController': a class defined in the script"):
        make_controller("__main__:MyController", robot, DT)
    assert controller_spec(DynamicSurface) == "dsc_framework.control.dynamic_surface:DynamicSurface"
    assert make_controller(controller_spec(DynamicSurface), robot, DT).name == "dsc"


def _build_in_worker(spec: str, folder: str) -> dict:
    from dsc_framework import RobotModel, urdf_path
    from dsc_framework.control import make_controller

    return make_controller(spec, RobotModel.from_urdf(urdf_path()), DT, search_dir=folder, kd=7.0).describe()


def test_a_spawned_worker_rebuilds_a_module_class(tmp_path: Path) -> None:
    mod = _module(tmp_path)
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        described = pool.apply(_build_in_worker, (f"{mod}:MyController", str(tmp_path)))
    assert described == {"name": "mine", "dt": DT, "kp": 100.0, "kd": 7.0}


def test_overriding_only_torque_is_refused() -> None:
    with pytest.raises(TypeError, match=r"OnlyTorque overrides torque\(\); override torque_unchecked"):

        class OnlyTorque(Controller):
            def torque(self, q, v, q_ref, v_ref, a_ref, wrenches=None):
                return np.zeros(self.model.nv)


def test_the_tutorial_controllers_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from dsc_framework.config import Scenario, prepare, run

    doc = (Path(__file__).resolve().parents[2] / "docs" / "controllers.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", doc, flags=re.S)
    mod = _module(tmp_path, blocks[0] + "\n" + blocks[1])  # the PD + gravity module, then the outer law
    monkeypatch.syspath_prepend(str(tmp_path))
    p = prepare(Scenario().with_options(simulation={"duration": 0.3}))
    for cls, compiled in (("MyController", False), ("MyOuterLaw", True)):
        py, native = (run(p, f"{mod}:{cls}", engine=e) for e in ("python", "auto"))
        assert type(make_controller(f"{mod}:{cls}", p.model, DT)).compiled_inverse_dynamics is compiled
        assert np.allclose(py.tau, native.tau, rtol=1e-9, atol=1e-9)
        assert np.abs(py.q - py.q_ref).max() < 0.1  # it tracks (measured over 4 s: 84 and 18 mrad)
    assert py.meta["gains"] == {"name": "MyOuterLaw", "dt": DT, "kp": 400.0, "kd": 40.0}


# ------------------------------------------- a user controller from a file: the CLI, sweeps, bad input

SCENARIO = """
[simulation]
duration = 0.3

[controllers]
run = ["mine"]

[controllers.mine]
{settings}
"""

SWEEP = """
[sweep]
executor = "{executor}"
workers = 1

[base]
scenario = "my.toml"

[grid]
controller = ["mine"]
disturbance_scale = [0.0, 1.0]

[grid.gains.mine]
kp = [3000.0, 4000.0]
"""


@pytest.fixture(scope="module")
def user_folder(tmp_path_factory: pytest.TempPathFactory):
    """A folder outside the package with the tutorial's ``my_controller.py``
    (docs/controllers.md, its first Python block) and ``my.toml`` using it."""
    folder = tmp_path_factory.mktemp("user")
    doc = (Path(__file__).resolve().parents[2] / "docs" / "controllers.md").read_text(encoding="utf-8")
    (folder / "my_controller.py").write_text(re.findall(r"```python\n(.*?)```", doc, flags=re.S)[0])
    settings = 'class = "my_controller:MyController"\nkp = 3000.0'
    (folder / "my.toml").write_text(SCENARIO.format(settings=settings))
    yield folder
    sys.modules.pop("my_controller", None)  # the next module of that name may live elsewhere


def test_user_controller_from_a_scenario_file_through_the_cli(user_folder: Path, tmp_path: Path) -> None:
    from dsc_framework.cli import main
    from dsc_framework.results.result import SimulationResult

    out = tmp_path / "out"
    rc = main(["run", str(user_folder / "my.toml"), "--controller", "mine", "--out", str(out), "--no-html"])
    # It runs to the end; its tip drifts about 10 cm, near the lost-track bound: exit status 1 if it crossed it.
    outcome = json.loads((out / "metrics.json").read_text())["controllers"]["mine"]["outcome"]
    assert outcome in ("tracked", "lost") and rc == (0 if outcome == "tracked" else 1)
    result = SimulationResult.load(out / "mine.npz")
    assert result.meta["gains"] == {"name": "pd_gravity", "dt": DT, "kp": 3000.0, "kd": 400.0}
    assert result.t[-1] == pytest.approx(0.3)
    # It tracks (the tutorial's PD + gravity: measured 100 mrad at most over these 0.3 s).
    assert np.abs(result.q - result.q_ref).max() < 0.2


@pytest.mark.slow
@pytest.mark.parametrize("executor", ["local", "dask"])
def test_user_controller_in_a_sweep(user_folder: Path, tmp_path: Path, executor: str) -> None:
    from dsc_framework.sweep import load_sweep, read_results, run_sweep

    if executor == "dask" and importlib.util.find_spec("distributed") is None:
        pytest.skip("dask.distributed is not installed (pip install 'dask[distributed]')")
    path = user_folder / f"sweep_{executor}.toml"
    path.write_text(SWEEP.format(executor=executor))
    sweep = load_sweep(path)
    report = run_sweep(sweep, tmp_path / executor)  # worker processes import my_controller by that name
    assert (report.done, report.ok) == (4, 4), read_results(report.results)
    rows = read_results(report.results)
    assert sorted(r["status"] for r in rows) == ["ok"] * 4
    assert sorted(json.loads(r["gains"])["kp"] for r in rows) == [3000.0, 3000.0, 4000.0, 4000.0]
    # The gains reach the worker's controller: a stiffer kp gives another torque history.
    tv = {(json.loads(r["gains"])["kp"], r["disturbance_scale"]): float(r["torque_tv_Nm"]) for r in rows}
    assert tv[(3000.0, "0.0")] != tv[(4000.0, "0.0")]


BAD_MODULES = {
    "broken_mod": "x = 1\ny = 1 / 0\n",
    "helper_mod": "def helper():\n    return 1\n",
}


#: The error's line: the ``[controllers.mine]`` header (8) for a class that does not
#: load, the key's own line for a bad name (9) or gain (10).
@pytest.mark.parametrize(
    "settings, line, match",
    [
        (
            'class = "my_controller:NoSuch"',
            8,
            r"module 'my_controller' \(.*\) has no attribute 'NoSuch'; "
            r"its Controller classes: \['Controller', 'MyController'\]",
        ),
        ('class = "no_such_mod:X"', 8, r"no module 'no_such_mod' in .* or sys.path; registry names: \['dsc'"),
        ('class = "pidd"', 9, r"unknown controller 'pidd'; valid controllers: \['dsc', 'smc', 'ctc'"),
        (
            'class = "broken_mod:C"',
            8,
            r"importing its module failed: ZeroDivisionError: division by zero "
            r"\(.*broken_mod\.py:2\)",
        ),
        ('class = "helper_mod:helper"', 8, r"'helper_mod:helper' is not a Controller subclass \(got function"),
        (
            'class = "my_controller:MyController"\nk = 3.0',
            10,
            r"unknown gain\(s\) \['k'\] for controller 'pd_gravity'; valid gains: \['kp', 'kd'\]",
        ),
        ('class = "adaptive"\ngamma = -1.0', 10, r"gamma must be a number >= 0, got -1.0"),
        ('class = "rbf_dsc"\ngamma = -1.0', 10, r"gain gamma must be finite and >= 0, got -1.0"),
    ],
)
def test_bad_controllers_in_a_scenario_file_are_one_line(
    user_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], settings: str, line: int, match: str
) -> None:
    from dsc_framework.cli import main

    for name, text in BAD_MODULES.items():
        (user_folder / f"{name}.py").write_text(text)
    path = user_folder / f"bad_{next(_count)}.toml"
    path.write_text(SCENARIO.format(settings=settings))
    try:
        rc = main(["run", str(path), "--controller", "mine", "--out", str(tmp_path / "out"), "--no-html"])
    finally:
        for name in BAD_MODULES:
            sys.modules.pop(name, None)
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith(f"dsc-sim: error: {path}, line {line}: "), err
    assert re.search(match, err), err
    assert not (tmp_path / "out").exists()  # nothing written
