"""Scenarios: frozen, validated descriptions of a run, loadable from TOML.

The paper's scenario (SCENARIO.md) is the default :class:`Scenario`; a TOML
file overrides any of its settings (see ``examples/paper.toml`` and the
README for the format). :func:`prepare` builds the models and tabulates the
references once; :func:`run` simulates one controller on it.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from .control import CONTROLLERS, make_controller
from .description import shipped_urdfs, urdf_path
from .disturbance import DISTURBANCES, make_disturbance
from .errors import ConfigError, DSCError, IKError, InputError
from .grasp import FrictionGrasp
from .model import RobotModel
from .result import SimulationResult
from .simulation import PLANT_LOAD_MODES, Plant, RunReference, simulate, tick_times
from .trajectory import PaperReference, TwoLinkIK, tabulate_joint_reference

__all__ = ["Scenario", "Prepared", "load_scenario", "prepare", "run", "INITIAL_MODES"]

#: Initial states: on the reference (default) or Table 1's theta(0) (errata 5).
INITIAL_MODES = ("on-reference", "paper-literal")
#: Table 1's theta(0), which does not put the tips at the start points (errata 5).
PAPER_LITERAL_Q0 = (0.0, math.pi / 2, math.pi, -math.pi / 2)
#: The start configuration on the reference's elbow branches (errata 5).
PAPER_SEED_Q0 = (0.0, 5 * math.pi / 6, math.pi, -5 * math.pi / 6)


@dataclass(frozen=True)
class Scenario:
    """One run's settings. Defaults: the paper's scenario (SCENARIO.md).

    Attributes:
        robot: a shipped URDF name (e.g. "paper_dual_arm") or a path.
        tool_frames: (contact 1, contact 2): the right and left arm's tips.
        path: transport path, "line" (SCENARIO.md's reading) or "arc" (our choice).
        initial: "on-reference" or "paper-literal" (Table 1's theta(0)).
        q_seed: configuration that picks the IK's elbow branches (and the start
            for "paper-literal" when ``q_initial`` is empty).
        q_initial: explicit initial configuration for "paper-literal" (default Table 1).
        duration: [s] (our choice: 4).
        control_rate: [Hz] (default 1000).
        substeps: RK4 steps per control period (default 1).
        plant_load: "actual" or "reference".
        load_mass, load_mu, load_width, load_safety: the grasp (Table 1; safety is ours).
        disturbance: kind and options, e.g. {"kind": "multisine", "scale": 1.0}.
        controllers: names to run (registry names).
        gains: per controller name, its gain keywords.
        transient: metrics' initial window [s] excluded in the "steady" figures (our choice: 0.2).
        source: the TOML file it came from, if any.
    """

    robot: str = "paper_dual_arm"
    tool_frames: tuple[str, str] = ("arm1_tip", "arm2_tip")
    path: str = "line"
    initial: str = "on-reference"
    q_seed: tuple[float, ...] = PAPER_SEED_Q0
    q_initial: tuple[float, ...] = PAPER_LITERAL_Q0
    duration: float = 4.0
    control_rate: float = 1000.0
    substeps: int = 1
    plant_load: str = "actual"
    load_mass: float = 1.0
    load_mu: float = 0.35
    load_width: float = 0.25
    load_safety: float = 1.0
    disturbance: dict[str, Any] = field(default_factory=lambda: {"kind": "multisine", "scale": 1.0})
    controllers: tuple[str, ...] = ("dsc", "smc", "ctc")
    gains: dict[str, dict[str, Any]] = field(default_factory=dict)
    transient: float = 0.2
    source: str | None = None

    def __post_init__(self) -> None:
        self.validate()

    # ------------------------------------------------------------ validation
    def validate(self) -> None:
        """Check every setting before anything runs; :class:`ConfigError` names the bad one."""

        def err(key: str, msg: str) -> ConfigError:
            return ConfigError(f"{key}: {msg}", self.source, _line_of(self.source, key))

        for key in ("duration", "control_rate", "load_mass", "load_mu", "load_width", "load_safety", "transient"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise err(key, f"must be a finite number, got {value!r}")
            if value <= 0 and key != "transient":
                raise err(key, f"must be > 0, got {value!r}")
        if self.transient < 0:
            raise err("transient", f"must be >= 0 [s], got {self.transient!r}")
        if self.load_safety < 1:
            raise err("load_safety", f"must be >= 1 (1 = the paper), got {self.load_safety!r}")
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) or self.substeps < 1:
            raise err("substeps", f"must be an integer >= 1, got {self.substeps!r}")
        try:
            tick_times(self.duration, self.control_rate)
        except InputError as e:
            raise err("duration", str(e)) from None
        if self.path not in ("line", "arc"):
            raise err("path", f"unknown path {self.path!r}; valid: 'line', 'arc'")
        if self.initial not in INITIAL_MODES:
            raise err("initial", f"unknown initial state {self.initial!r}; valid: {list(INITIAL_MODES)}")
        if self.plant_load not in PLANT_LOAD_MODES:
            raise err("plant_load", f"unknown plant load mode {self.plant_load!r}; valid: {list(PLANT_LOAD_MODES)}")
        for key in ("q_seed", "q_initial"):
            value = getattr(self, key)
            if not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value):
                raise err(key, f"must be finite numbers, got {list(value)!r}")
        if len(self.tool_frames) != 2 or not all(isinstance(f, str) for f in self.tool_frames):
            raise err("tool_frames", f"must be two frame names, got {list(self.tool_frames)!r}")
        if not self.controllers:
            raise err("controllers", "needs at least one controller")
        for name in self.controllers:
            if name not in CONTROLLERS:
                raise err("controllers", f"unknown controller {name!r}; valid controllers: {list(CONTROLLERS)}")
        for name, gains in self.gains.items():
            if name not in CONTROLLERS:
                raise err(name, f"gains for unknown controller {name!r}; valid controllers: {list(CONTROLLERS)}")
            if not isinstance(gains, dict):
                raise err(name, f"gains must be a table of gain = value, got {gains!r}")
        kind = self.disturbance.get("kind")
        if kind not in DISTURBANCES:
            raise err("kind", f"unknown disturbance kind {kind!r}; valid kinds: {list(DISTURBANCES)}")
        robot = self.robot
        if robot not in shipped_urdfs() and not Path(robot).is_file():
            raise err(
                "urdf",
                f"robot {robot!r} is neither a shipped URDF ({', '.join(shipped_urdfs())}) nor an existing file",
            )

    def with_options(self, **changes: Any) -> Scenario:
        """A copy with some settings changed (validated)."""
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The settings as plain data (for metrics.json)."""
        d = asdict(self)
        d["tool_frames"] = list(self.tool_frames)
        d["controllers"] = list(self.controllers)
        d["q_seed"] = list(self.q_seed)
        d["q_initial"] = list(self.q_initial)
        return d

    def urdf_file(self) -> Path:
        return urdf_path(self.robot) if self.robot in shipped_urdfs() else Path(self.robot)


# ---------------------------------------------------------------------- TOML
_TOML_KEYS: dict[str, dict[str, str]] = {
    "robot": {"urdf": "robot", "tool_frames": "tool_frames"},
    "reference": {"path": "path", "initial": "initial", "q_seed": "q_seed", "q_initial": "q_initial"},
    "simulation": {
        "duration": "duration",
        "control_rate": "control_rate",
        "substeps": "substeps",
        "plant_load": "plant_load",
    },
    "load": {"mass": "load_mass", "mu": "load_mu", "width": "load_width", "safety": "load_safety"},
    "metrics": {"transient": "transient"},
}
_TOP_LEVEL = {*_TOML_KEYS, "disturbance", "controllers"}


def _toml_location(key: str) -> tuple[str | None, str | None]:
    """(section, key) in the TOML file of a Scenario attribute or TOML key."""
    for section, keys in _TOML_KEYS.items():
        for tk, attr in keys.items():
            if key in (attr, tk):
                return section, tk
    extra = {"controllers": ("controllers", "run"), "run": ("controllers", "run"), "kind": ("disturbance", "kind"),
             "disturbance": ("disturbance", None)}
    if key in extra:
        return extra[key]
    if key in CONTROLLERS:
        return f"controllers.{key}", None
    return None, key


def _line_of(source: str | None, key: str | None, section: str | None = None) -> int | None:
    """1-based line of a setting in a TOML file, for messages: ``key =`` inside
    ``[section]`` (the section's header line when ``key`` is None or absent)."""
    if not source:
        return None
    try:
        lines = Path(source).read_text(encoding="utf-8").splitlines()
    except OSError:
        return None
    if section is None and key is not None:
        section, key = _toml_location(key)
    current: str | None = None
    header_line = None
    key_pat = re.compile(rf"^\s*\"?{re.escape(key)}\"?\s*=") if key else None
    for i, line in enumerate(lines, start=1):
        m = re.match(r"^\s*\[+\s*([^\]]+?)\s*\]+", line)
        if m:
            current = m.group(1)
            if section is not None and current == section and header_line is None:
                header_line = i
            continue
        if key_pat is not None and key_pat.match(line) and (section is None or current == section):
            return i
    return header_line


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario TOML file; :class:`ConfigError` names the file, line and problem.

    Relative URDF paths are resolved against the file's folder.
    """
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise ConfigError("scenario file not found", src)
    text = path.read_text(encoding="utf-8")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"line (\d+)", str(e))
        raise ConfigError(f"malformed TOML: {e}", src, int(m.group(1)) if m else None) from None

    def fail(key: str | None, msg: str, section: str | None = None) -> ConfigError:
        return ConfigError(msg, src, _line_of(src, key, section))

    unknown = sorted(set(raw) - _TOP_LEVEL)
    if unknown:
        raise fail(None, f"unknown section {unknown[0]!r}; valid sections: {sorted(_TOP_LEVEL)}", unknown[0])
    kwargs: dict[str, Any] = {"source": src}
    for section, keys in _TOML_KEYS.items():
        table = raw.get(section, {})
        if not isinstance(table, dict):
            raise fail(section, f"[{section}] must be a table")
        for key, value in table.items():
            if key not in keys:
                raise fail(key, f"unknown key {key!r} in [{section}]; valid keys: {sorted(keys)}", section)
            kwargs[keys[key]] = value
    if "robot" in kwargs:
        r = kwargs["robot"]
        if not isinstance(r, str):
            raise fail("urdf", f"[robot] urdf must be a string, got {r!r}")
        if r not in shipped_urdfs() and not Path(r).is_absolute():
            kwargs["robot"] = str((path.parent / r).resolve())
    for key in ("tool_frames", "q_seed", "q_initial"):
        if key in kwargs:
            if not isinstance(kwargs[key], list):
                raise fail(key, f"{key} must be a list, got {kwargs[key]!r}")
            kwargs[key] = tuple(kwargs[key])
    dist = raw.get("disturbance")
    if dist is not None:
        if not isinstance(dist, dict):
            raise fail("disturbance", "[disturbance] must be a table")
        kwargs["disturbance"] = {"kind": "multisine", **dist}
    ctrl = raw.get("controllers")
    if ctrl is not None:
        if not isinstance(ctrl, dict):
            raise fail("controllers", "[controllers] must be a table")
        run_list = ctrl.get("run", list(Scenario.controllers))
        if not isinstance(run_list, list) or not all(isinstance(x, str) for x in run_list):
            raise fail("run", f"[controllers] run must be a list of names, got {run_list!r}")
        kwargs["controllers"] = tuple(run_list)
        gains = {k: v for k, v in ctrl.items() if k != "run"}
        for name, table in gains.items():
            if not isinstance(table, dict):
                raise fail(name, f"[controllers.{name}] must be a table of gains, got {table!r}")
        kwargs["gains"] = gains
    try:
        scn = Scenario(**kwargs)
    except ConfigError:
        raise
    except TypeError as e:
        raise ConfigError(f"bad setting: {e}", src) from None
    # Check gains and disturbance options now, before anything runs.
    _check_components(scn)
    return scn


def _check_components(scn: Scenario) -> None:
    """Build the controllers and the disturbance once on a stand-in model size
    so bad gains or options fail before any run."""
    robot = RobotModel.from_urdf(scn.urdf_file())
    for name in scn.controllers:
        gains = scn.gains.get(name, {})
        try:
            make_controller(name, robot, 1.0 / scn.control_rate, **gains)
        except DSCError as e:
            bad = next((g for g in gains if re.search(rf"\b{re.escape(g)}\b", str(e))), None)
            line = _line_of(scn.source, bad, f"controllers.{name}")
            raise ConfigError(f"controller {name!r}: {e}", scn.source, line) from None
    opts = {k: v for k, v in scn.disturbance.items() if k != "kind"}
    try:
        make_disturbance(scn.disturbance["kind"], robot.nv, **opts)
    except DSCError as e:
        bad = next((o for o in opts if re.search(rf"\b{re.escape(o)}\b", str(e))), None)
        raise ConfigError(f"disturbance: {e}", scn.source, _line_of(scn.source, bad, "disturbance")) from None


# ---------------------------------------------------------------------- building and running
@dataclass(frozen=True)
class Prepared:
    """What every controller's run of a scenario shares: models, grasp, references, initial state."""

    scenario: Scenario
    model: RobotModel
    grasp: FrictionGrasp
    reference: RunReference
    q0: np.ndarray
    v0: np.ndarray
    urdf_text: str


def _two_link_chains(model: RobotModel, frames: tuple[str, ...], q_seed: np.ndarray) -> list[TwoLinkIK] | None:
    """Analytic IK chains when every tool frame ends a planar 2-link chain, else None."""
    pm = model.model
    chains = []
    for frame in frames:
        jid = pm.frames[model.frame_id(frame)].parentJoint
        parent = pm.parents[jid]
        if jid == 0 or parent == 0:
            return None
        names = [pm.names[parent], pm.names[jid]]
        elbow = 1 if q_seed[pm.joints[jid].idx_q] >= 0 else -1
        try:
            chains.append(TwoLinkIK(model, names, frame, elbow))
        except IKError:
            return None
    return chains


def prepare(scn: Scenario) -> Prepared:
    """Load the robot, build the grasp and tabulate the references at the ticks."""
    urdf = scn.urdf_file()
    model = RobotModel.from_urdf(urdf)
    for f in scn.tool_frames:
        model.frame_id(f)
    seed = np.asarray(scn.q_seed, dtype=float)
    if seed.shape != (model.nq,):
        raise ConfigError(f"q_seed has {seed.size} entries; the robot has nq = {model.nq}", scn.source,
                          _line_of(scn.source, "q_seed"))
    t = tick_times(scn.duration, scn.control_rate)
    task = PaperReference(path=scn.path, width=scn.load_width).sample(t)
    chains = _two_link_chains(model, scn.tool_frames, seed)
    joint = tabulate_joint_reference(model, list(scn.tool_frames), t, task, seed, chains)
    grasp = FrictionGrasp(
        frames=scn.tool_frames,
        mass=scn.load_mass,
        mu=scn.load_mu,
        gravity=model.gravity,
        safety=scn.load_safety,
        size=(scn.load_width, 0.1, 0.1),
    )
    reference = RunReference(
        t=t, q=joint.q, v=joint.v, a=joint.a, tips=task.p, load=task.load, load_acc=task.load_dd, grasp=task.grasp
    )
    if scn.initial == "on-reference":
        q0, v0 = joint.q[0].copy(), joint.v[0].copy()
    else:
        q0 = np.asarray(scn.q_initial, dtype=float)
        if q0.shape != (model.nq,):
            raise ConfigError(f"q_initial has {q0.size} entries; the robot has nq = {model.nq}", scn.source,
                              _line_of(scn.source, "q_initial"))
        v0 = np.zeros(model.nv)
    return Prepared(scn, model, grasp, reference, q0, v0, urdf.read_text(encoding="utf-8"))


def run(
    prepared: Prepared,
    controller: str,
    *,
    plant_model: RobotModel | None = None,
    plant_grasp: FrictionGrasp | None = None,
    on_divergence: str = "raise",
    progress: Any = None,
) -> SimulationResult:
    """Simulate one controller on a prepared scenario.

    ``plant_model`` and ``plant_grasp`` (optional) are the plant's own robot
    and load, e.g. perturbed copies; the controller always uses the nominal ones.
    """
    scn = prepared.scenario
    model = prepared.model
    dt = 1.0 / scn.control_rate
    ctrl = make_controller(controller, model, dt, **scn.gains.get(controller, {}))
    opts = {k: v for k, v in scn.disturbance.items() if k != "kind"}
    disturbance = make_disturbance(scn.disturbance["kind"], model.nv, **opts)
    plant = Plant(plant_model or model, plant_grasp or prepared.grasp, disturbance, scn.plant_load)
    meta = {
        "scenario": scn.to_dict(),
        "disturbance": disturbance.describe(),
        "robot": {"urdf": prepared.urdf_text},
    }
    return simulate(
        plant,
        ctrl,
        prepared.reference,
        prepared.q0,
        prepared.v0,
        substeps=scn.substeps,
        on_divergence=on_divergence,
        meta=meta,
        progress=progress,
        expected_grasp=prepared.grasp,
    )


def fields_of_scenario() -> list[str]:
    """Names of the scenario's settings."""
    return [f.name for f in fields(Scenario)]
