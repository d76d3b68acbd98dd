"""``dsc-sim``: the command line.

Subcommands:
  run [FILE.toml]          the paper's scenario (or a scenario file, or --robot ROBOT:
                           a zero-config run chosen from the model): runs the
                           controllers, prints a comparison table, writes runs,
                           figures, metrics.json and the playback HTML
  check-model URDF         summary of a URDF and the model identities at random states
                           (--against mujoco: M, bias, gravity, Jacobians against MuJoCo's)
  check-reference FILE     the tool Jacobian's conditioning and the joint-limit
                           margins along a scenario's reference
  frames ROBOT             every frame's world position and orientation (--q, --scenario)
  export-html RUN FILE     a saved run's self-contained HTML playback
  play RUN [RUN ...]       live meshcat playback of saved runs
  sweep FILE.toml          many runs in parallel (local processes or dask), results
                           appended as they finish (--resume), summary tables and plots

Exit status: 0 done; 1 ``run``: a controller lost its track, diverged or
failed (its files, the table, metrics.json, the figures and the page are still
written for every controller, with one warning line per failed controller),
``check-model``: a model identity fails; 2 bad input: a scenario, an option or
a file (one line, ``dsc-sim: error: ...``); 3 an unexpected failure inside
dsc-sim (one line; ``DSC_SIM_TRACEBACK=1`` shows the traceback); 130
interrupted (Ctrl-C); 143 terminated (SIGTERM).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
import warnings
from collections.abc import Iterator, Sequence
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

from . import __version__
from .cli_checks import check_count, check_folder, check_page, check_seed, check_zmq_url
from .errors import DSCError, InputError
from .fileio import OutputFiles, atomic_write_text
from .results.report import metrics_json, run_table, saturation_note
from .simulation.native import ENGINES

ENGINE_HELP = (
    "simulation engine: native (the compiled plant step), python, or auto (native when it builds; "
    "default: $DSC_FRAMEWORK_ENGINE or auto)"
)

__all__ = ["main"]

#: The figures ``dsc-sim run`` may write (results.figures.write_figures), claimed before the runs.
FIGURES = (
    "fig3_disturbance",
    "fig4_joints",
    "fig5_tip_paths",
    "torques",
    "errors",
    "friction_use",
    "lyapunov",
    "contact_forces",
)


def _warn(message: str) -> None:
    print(f"dsc-sim: warning: {message}", file=sys.stderr)


#: ``run --initial`` choices (the scenario's initial modes).
RUN_INITIAL = ["on-reference", "paper-literal", "at-rest"]


class _Progress:
    """A one-line progress bar on stderr, shown only on a terminal."""

    def __init__(self, label: str, enabled: bool) -> None:
        self.label = label
        self.enabled = enabled and sys.stderr.isatty()
        self.start = time.perf_counter()

    def __call__(self, k: int, n: int) -> None:
        if not self.enabled:
            return
        frac = k / max(n - 1, 1)
        width = 30
        bar = "#" * int(width * frac) + "-" * (width - int(width * frac))
        elapsed = time.perf_counter() - self.start
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        sys.stderr.write(f"\r{self.label:>5} [{bar}] {100 * frac:5.1f}%  {elapsed:5.1f} s  eta {eta:4.1f} s")
        if k >= n:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _engine(name: str | None, quiet: bool) -> str:
    """Resolve the simulation engine once (building the native step if needed),
    printing a fallback warning as one line."""
    from .simulation.native import resolve_engine

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        engine, _ = resolve_engine(name, verbose=not quiet)
    for w in caught:
        _warn(str(w.message))
    return engine


def _cmd_build_native(args: argparse.Namespace) -> int:
    from .simulation import native

    before = native.last_build
    path = native.build(force=args.force, verbose=True)
    native.load()
    report = native.last_build
    if report is not None and report is not before:
        print(report.summary())
    else:
        print("already built (a module this installation compiled; --force rebuilds it)")
    print(f"native plant step: {path}")
    return 0


def _registry_names() -> list[str]:
    from .control import CONTROLLERS

    return list(CONTROLLERS)


def _controller_choices(scn: Any) -> tuple[list[str], list[str], list[str]]:
    """What ``--controller`` may name for a scenario: its ``[controllers] run``
    entries, its other ``[controllers.NAME]`` tables, and the registry's names."""
    from .control import CONTROLLERS

    runs = list(scn.controllers.run)
    tables = [n for n in scn.controllers.settings if n not in runs and n not in CONTROLLERS]
    registry = [n for n in CONTROLLERS if n not in runs]
    return runs, tables, registry


def _choices_text(runs: Sequence[str], tables: Sequence[str], registry: Sequence[str]) -> str:
    text = f"the scenario runs {', '.join(runs)}"
    if tables:
        text += f"; its other [controllers] tables: {', '.join(tables)}"
    return text + (f"; the registry's controllers: {', '.join(registry)}" if registry else "")


def _chosen_controllers(scn: Any, given: Sequence[str]) -> tuple[str, ...]:
    """The ``--controller`` names (repeated or comma lists), each checked
    against :func:`_controller_choices`: an :class:`InputError` names the
    unknown one and lists the choices."""
    from .errors import InputError

    names = tuple(c for arg in given for c in arg.split(",") if c)
    runs, tables, registry = _controller_choices(scn)
    valid = [*runs, *tables, *registry]
    for name in names:
        if name not in valid and ":" not in name:
            raise InputError(
                f"--controller {name!r} is not a controller of this scenario: {_choices_text(runs, tables, registry)}",
                key="controller",
                value=name,
                valid=valid,
            )
    if not names:
        raise InputError("--controller needs a controller name", key="controller", value="", valid=valid)
    return names


def _run_one(prepared: Any, name: str, progress: Any, engine: str) -> tuple[Any, str]:
    """One controller's run on the prepared scenario, and "" or why it could not
    run. A failure in the middle of a run (a divergence, the controller's or the
    plant's failure) comes back as a truncated result (``config.run``'s
    ``on_failure = "return"``); a :class:`PhysicsError` that escapes it (before
    the first tick) leaves no run (None) and its message: a result to report,
    never the end of the comparison."""
    from .config import run
    from .errors import PhysicsError

    try:
        return run(prepared, name, progress=progress, engine=engine), ""
    except PhysicsError as err:
        return None, str(err)


def _outcome(res: Any, m: dict[str, Any], why: str) -> tuple[str, str, str]:
    """A run's outcome ("tracked", "lost", "diverged", "failed"), its table
    entry ("diverged at 0.412 s") and its one-line account ("" when tracked),
    from its metrics' ``outcome``, ``tracking_lost`` and ``failure``."""
    from .results.metrics import outcome as run_outcome
    from .results.report import outcome_text

    if res is None:
        return "failed", "failed", f"failed: {why}"
    outcome = m.get("outcome") or run_outcome(res)
    failure = m.get("failure") if isinstance(m.get("failure"), dict) else res.meta.get("failure")
    end = float(res.t[-1]) if res.t.size else None
    short = outcome_text({**m, "outcome": outcome}, failure if isinstance(failure, dict) else None, end)
    if outcome == "tracked":
        return outcome, short, ""
    detail = res.message
    lost = m.get("tracking_lost")
    if outcome == "lost" and isinstance(lost, dict):
        joint = "joint" in lost
        where = f"joint {lost['joint']!r}" if joint else f"tool frame {lost.get('frame')!r}"
        unit, scale = ("rad", 1.0) if joint else ("mm", 1e3)
        detail = (
            f"{where} is {scale * lost['error']:.4g} {unit} off its reference (bound {scale * lost['bound']:.4g} "
            f"{unit}; [metrics] lost_joint_error, lost_tip_error)"
        )
    return outcome, short, f"{short}: {detail}" if detail else short


def _cmd_run(args: argparse.Namespace) -> int:
    """``dsc-sim run``: every controller of the scenario, one after the other;
    each run's files, the table, metrics.json, the figures and the page for
    every controller, whatever became of the others. Exit status 0 when every
    controller tracked its reference, 1 when one lost it, diverged or failed
    (the table and a warning line say which and when)."""
    from .config import Scenario, load_scenario, prepare
    from .names import check_name

    names = tuple(c for arg in args.controller or () for c in arg.split(",") if c)
    for name in names:  # each becomes NAME.npz and NAME.csv in --out
        check_name(name, "controller name", "--controller")
    zero = zero_config_scenario(args) if args.robot else None
    if zero is not None:
        scn = zero.scenario
    else:
        if args.frame:
            raise InputError("--frame names the tool frames of a zero-config run: give it with --robot ROBOT")
        scn = load_scenario(args.scenario) if args.scenario else Scenario()
    changes: dict[str, dict[str, Any]] = {}
    if args.controller and zero is None:
        changes["controllers"] = {"run": _chosen_controllers(scn, args.controller)}
    for opt, section in (
        ("path", "reference"),
        ("initial", "reference"),
        ("duration", "simulation"),
        ("control_rate", "simulation"),
        ("plant_load", "simulation"),
        ("substeps", "simulation"),
    ):
        if zero is not None and opt in ("duration", "control_rate"):
            continue  # the zero-config scenario was built with them
        value = getattr(args, opt)
        if value is not None:
            changes.setdefault(section, {})[opt] = value
    if args.disturbance_scale is not None:
        changes["disturbance"] = {"options": {**scn.disturbance.options, "scale": args.disturbance_scale}}
    if changes:
        scn = scn.with_options(**changes)
    out = check_folder(args.out)
    html = None if args.no_html else check_page(args.html or out / "playback.html", "--html")
    files = OutputFiles(force=args.force, warn=_warn)
    outputs = _run_outputs(scn.controllers.run, out, html, not args.no_figures)
    _claim(files, outputs, html)
    written = _check_scenario_file(args.write_scenario, files)
    if zero is not None and not args.quiet:
        print("\n".join(zero.lines()))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        prepared = prepare(scn)
    for w in caught:
        _warn(str(w.message))
    if html is not None:  # a mesh the page cannot draw fails now, not after the runs
        from .visualization.geometry import check_visuals

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_visuals(prepared.urdf_text, f"the robot of {scn.source or 'the paper scenario'}")
        for w in caught:
            _warn(str(w.message))
    _print_derived(prepared, args.quiet)
    if written is not None:
        _write_scenario(written, prepared, zero, files, args.quiet)
    engine = _engine(args.engine, args.quiet)
    with _run_set(out, outputs, html, args.force):
        return _run_controllers(args, scn, prepared, engine, out, html, files, zero)


def _run_outputs(names: Sequence[str], out: Path, html: Path | None, figures: bool) -> list[Path]:
    """Every file ``dsc-sim run`` may write for controllers ``names``."""
    paths = [out / f"{name}.{ext}" for name in names for ext in ("npz", "csv")] + [out / "metrics.json"]
    if figures:
        paths += [out / f"{name}.png" for name in FIGURES]
    return paths + ([html] if html is not None else [])


def _claim(files: OutputFiles, outputs: list[Path], html: Path | None) -> None:
    files.claim(*(p for p in outputs if p != html))
    if html is not None:
        files.claim(html, option="--html")


def _is_run_file(name: str, listed: set[str]) -> bool:
    """Whether a file a ``dsc-sim run`` wrote before run records existed belongs to its run set
    (a run's ``NAME.csv`` only beside its ``NAME.npz``: a sweep's summary.csv is not one)."""
    stem, _, ext = name.rpartition(".")
    if ext == "csv":
        return f"{stem}.npz" in listed
    return name in ("metrics.json", "playback.html") or (ext == "png" and stem in FIGURES) or ext == "npz"


@contextmanager
def _run_set(out: Path, outputs: list[Path], html: Path | None, force: bool) -> Iterator[None]:
    """Hold ``out``'s lock (a second run or sweep into it is refused, naming
    this process) and write the run as one set (:class:`~dsc_framework.fileio.RunSet`):
    marked "in progress" first, the previous run's files removed, "complete"
    once every file is written; the page's folder, if elsewhere, is locked too."""
    from .fileio import MANIFEST, RunSet, folder_lock

    with folder_lock(out, "dsc-sim run"), ExitStack() as stack:
        if html is not None and html.parent.resolve() != out.resolve():
            stack.enter_context(folder_lock(html.parent, "dsc-sim run"))
        _claim(OutputFiles(force=force), outputs, html)  # again, under the lock
        runs = RunSet(out, "dsc-sim run", _is_run_file)
        runs.begin([p.name for p in outputs if p.parent == out])
        try:
            yield
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: say what is left (an error says so itself)
            _warn(f"{str(out)!r} holds an incomplete run (marked 'in progress' in its {MANIFEST}; no metrics.json)")
            raise
        runs.finish()


def _run_controllers(
    args: argparse.Namespace,
    scn: Any,
    prepared: Any,
    engine: str,
    out: Path,
    html: Path | None,
    files: OutputFiles,
    zero: Any = None,
) -> int:
    from .errors import RunFailedWarning, TrackingLostWarning
    from .results import metrics as mt

    results = []
    report: dict[str, Any] = {}
    outcomes: dict[str, str] = {}
    for name in scn.controllers.run:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res, why = _run_one(prepared, name, _Progress(name, not args.quiet), engine)
        for w in caught:  # slip, drop ...: one line each, naming the run (its failure or lost track: below)
            if not issubclass(w.category, (RunFailedWarning, TrackingLostWarning)):
                _warn(f"{name}: {w.message}")
        if res is None:
            report[name] = {"outcome": "failed", "message": why}
        else:
            results.append(res)
            files.record(res.save(out / f"{name}.npz"), res.to_csv(out / f"{name}.csv"))
            report[name] = mt.summary_record(res, scn.metrics.transient)
        outcome, outcomes[name], line = _outcome(res, report[name], why)
        report[name].setdefault("outcome", outcome)
        if outcome != "tracked":
            _warn(f"{name}: {line}")
        note = saturation_note(name, report[name], res.meta.get("robot", {}).get("joint_names", [])) if res else None
        if note:
            _warn(note)
    written = ["runs .npz/.csv"] if results else []
    if results and not args.no_figures:
        from .results.figures import write_figures

        files.record(*write_figures(results, out))
        written.append("figures .png")
    doc = {"scenario": prepared.scenario.to_dict(), "controllers": report}
    files.record(atomic_write_text(out / "metrics.json", metrics_json(doc)))
    written.append("metrics.json")
    if html is not None and results:
        from .visualization import export_html

        files.record(export_html(results, html))
        written.append(f"playback {html}")
    if not args.quiet:
        print(_scenario_line(scn, prepared, zero))
        print(run_table(report, load=prepared.grasp is not None, outcomes=outcomes))
        print(f"wrote {out}/ ({', '.join(written)})")
    bad = [name for name, m in report.items() if m.get("outcome") != "tracked"]
    return RUN_FAILED if bad else 0


#: ``dsc-sim run``'s exit status when a controller lost its track, diverged or failed.
RUN_FAILED = 1


def _scenario_line(scn: Any, prepared: Any, zero: Any = None) -> str:
    """The first line of ``dsc-sim run``'s report: the scenario and its settings
    (the plant's load only for a scenario that has one)."""
    ref, sim = scn.reference, scn.simulation
    kind = f"path {ref.path}" if ref.kind == "paper" else f"{ref.kind} reference"
    load = f", plant load {sim.plant_load}" if prepared.grasp is not None else ", no load"
    return (
        f"scenario: {scn.source or ('zero-config: ' + zero.robot if zero else 'the paper (built-in)')}; "
        f"{kind}, initial {ref.initial}, "
        f"{sim.duration:g} s at {sim.control_rate:g} Hz{load}, disturbance {scn.disturbance.as_dict()}"
    )


def zero_config_scenario(args: argparse.Namespace) -> Any:
    """``run --robot ROBOT [--frame FRAME ...]``: the zero-config scenario
    (:func:`dsc_framework.config.zero_config.zero_config`), with the run's
    ``--duration``, ``--control-rate`` and ``--controller``."""
    from .config.zero_config import ZERO_CONFIG_DURATION, zero_config
    from .errors import InputError

    if args.scenario:
        raise InputError(
            f"give a scenario file or --robot, not both (got {args.scenario!r} and --robot {args.robot!r})",
            key="robot",
            value=args.robot,
        )
    controllers = tuple(c for arg in args.controller or () for c in arg.split(",") if c) or ("dsc", "smc", "ctc")
    return zero_config(
        args.robot,
        tuple(args.frame or ()),
        duration=args.duration if args.duration is not None else ZERO_CONFIG_DURATION,
        control_rate=args.control_rate if args.control_rate is not None else 1000.0,
        controllers=controllers,
    )


def _check_scenario_file(path: str | None, files: OutputFiles) -> Path | None:
    """``--write-scenario FILE``, checked before anything runs."""
    from .errors import InputError

    if path is None:
        return None
    p = Path(path)
    if p.suffix != ".toml":
        raise InputError(f"--write-scenario writes a .toml file, got {path!r}", key="write_scenario", value=path)
    if not p.parent.is_dir():
        raise InputError(
            f"--write-scenario: the folder {str(p.parent)!r} does not exist", key="write_scenario", value=path
        )
    files.claim(p, option="--write-scenario")
    return p


def _write_scenario(path: Path, prepared: Any, zero: Any, files: OutputFiles, quiet: bool) -> None:
    """The prepared scenario (every derived value written in) as an editable TOML file."""
    from .config.writer import scenario_toml

    header = [
        "Written by dsc-sim run --write-scenario: every value this run used, the ones derived from",
        "the model included (docs/defaults.md); `dsc-sim run FILE` runs it again the same.",
    ]
    if zero is not None:
        header += ["", *(line.strip() for line in zero.lines())]
    files.record(atomic_write_text(path, scenario_toml(prepared.scenario, "\n".join(header))))
    if not quiet:
        print(f"wrote the scenario to {path}")


def _print_derived(prepared: Any, quiet: bool) -> None:
    """The defaults derived from the model for this run (config.defaults), one short block."""
    if quiet or prepared.derived.empty:
        return
    print("derived from the model (docs/defaults.md):")
    for line in prepared.derived.lines(prepared.scenario.disturbance.kind):
        print(f"  {line}")


def _armature(items: Sequence[str] | None, robot: Any) -> Any:
    """``--armature`` values (``JOINT=VALUE``, or ``VALUE`` for every joint [kg m^2]) applied to ``robot``."""
    from .errors import InputError

    if not items:
        return robot
    table: dict[str, float] = {}
    for item in items:
        name, _, text = item.rpartition("=")
        try:
            value = float(text)
        except ValueError:
            raise InputError(
                f"--armature takes JOINT=VALUE or VALUE [kg m^2], got {item!r}",
                key="armature",
                value=item,
                valid="JOINT=VALUE or VALUE",
            ) from None
        for joint in [name] if name else robot.joint_names:
            table[joint] = value
    return robot.with_armature(table)


def _load_robot(spec: str, free_flyer: bool) -> Any:
    """A robot spec as a RobotModel, on a free-flyer root joint if asked."""
    import pinocchio as pin

    from .errors import ModelError
    from .model.robot import RobotModel
    from .model.robots import resolve_robot

    source = resolve_robot(spec)
    text = source.text()
    if "<robot" not in text:  # else it would be taken for a path, and echoed
        raise ModelError(f"{str(source.path)!r} is not a URDF: it has no <robot> element")
    try:
        robot = RobotModel.from_urdf(
            text, root_joint=pin.JointModelFreeFlyer() if free_flyer else None, where=str(source.path)
        )
    except ModelError as err:
        if free_flyer:
            raise
        try:  # a sound URDF that only fails on a fixed base has no moving joint
            RobotModel.from_urdf(text, root_joint=pin.JointModelFreeFlyer(), where=str(source.path))
        except ModelError:
            raise err from None
        raise ModelError(f"robot {spec!r} has no moving joint on a fixed base (nv = 0): add --free-flyer") from err
    return RobotModel(robot.model, name=robot.name, source=str(source.path))


#: Most random states ``check-model --states`` checks (our choice: 20 take about a second on a large robot).
MAX_STATES = 10_000


def _cmd_check_model(args: argparse.Namespace) -> int:
    from .verify.checks import conditioning_line, format_report, model_summary, run_identity_checks

    check_count(args.states, "--states", low=1, high=MAX_STATES)
    check_seed(args.seed)

    if args.against == "mujoco":
        from .verify import mujoco as mj

        if not mj.available():
            print(f"dsc-sim: {mj.INSTALL_HINT}", file=sys.stderr)
            return 2
        report = mj.compare(args.urdf, n_states=args.states, seed=args.seed, free_flyer=args.free_flyer)
        print(report.text())
        return 0 if report.passed else 1
    robot = _armature(args.armature, _load_robot(args.urdf, args.free_flyer))
    print(model_summary(robot))
    print(conditioning_line(robot, n_states=args.states, seed=args.seed))
    results = run_identity_checks(robot, n_states=args.states, seed=args.seed)
    print(format_report(results))
    ok = all(r.passed for r in results)
    print("all model identities hold" if ok else "SOME MODEL IDENTITIES FAIL: do not trust a controller on this model")
    return 0 if ok else 1


def _cmd_check_reference(args: argparse.Namespace) -> int:
    """The conditioning and joint-limit margins along a scenario's reference (no controller is built)."""
    import numpy as np

    from .config import load_scenario, prepare
    from .references.conditioning import path_conditioning

    if args.rows < 2:
        raise InputError(f"--rows must be >= 2, got {args.rows}", key="rows", value=args.rows, valid=">= 2")
    scn = load_scenario(args.scenario, controllers=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        prepared = prepare(scn)
    for w in caught:
        _warn(str(w.message))
    ref = prepared.reference
    frames = list(prepared.scenario.robot.tool_frames)
    oriented = [False] * len(frames)
    if ref.tip_rotations is not None:
        oriented = [bool(np.all(np.isfinite(ref.tip_rotations[0, i]))) for i in range(len(frames))]
    pc = path_conditioning(prepared.model, frames, oriented, ref.t, ref.q, count=args.rows)
    held = [f"{f} ({'orientation held' if o else 'position'})" for f, o in zip(frames, oriented, strict=True)]
    print(
        f"reference of {args.scenario}: {prepared.scenario.reference.kind}, {ref.t.size} ticks, "
        f"frames {', '.join(held)}; robot {prepared.model.name!r}, {prepared.model.nv} joints"
    )
    print("sigma: the smallest singular value of the reach-scaled tool Jacobian (0: singular; docs/defaults.md)")
    print("margin: the joint nearest a position limit, its distance as a share of its range")
    print(f"{'t [s]':>8}  {'sigma':>9}  {'margin':>8}  joint")
    for k in range(pc.t.size):
        m = f"{100 * pc.margin[k]:7.3g}%" if np.isfinite(pc.margin[k]) else f"{'-':>8}"
        print(f"{pc.t[k]:8.4g}  {pc.sigma[k]:9.4g}  {m}  {pc.margin_joint[k]}")
    print(pc.summary())
    return 0


def _parse_q(text: Sequence[str], nq: int, robot_name: str) -> Any:
    """--q values (numbers separated by spaces or commas) as an array of nq numbers."""
    import numpy as np

    from .errors import InputError

    items = [x for arg in text for x in arg.replace(",", " ").split()]
    valid = f"{nq} finite numbers (nq of robot {robot_name!r})"
    try:
        q = np.array([float(x) for x in items])
    except ValueError:
        raise InputError(f"--q must be {valid}, got {' '.join(items)!r}", key="q", value=items, valid=valid) from None
    if q.shape != (nq,) or not np.all(np.isfinite(q)):
        raise InputError(f"--q must be {valid}, got {len(items)}: {' '.join(items)}", key="q", value=items, valid=valid)
    return q


def _cmd_frames(args: argparse.Namespace) -> int:
    from .errors import InputError
    from .verify.describe import frame_table

    if args.scenario:
        if args.robot or args.free_flyer:
            raise InputError("frames: give a robot or --scenario, not both", key="robot", value=args.robot)
        from .config import build_robot, load_scenario

        scn = load_scenario(args.scenario, controllers=False)  # inspecting: no controller module is imported
        robot = build_robot(scn).model
        seed = scn.reference.q_seed
        where = "q_seed of the scenario" if seed else "neutral configuration"
        q = robot.check_q(seed) if seed else robot.neutral()
    elif args.robot:
        robot = _load_robot(args.robot, args.free_flyer)
        q, where = robot.neutral(), "neutral configuration"
    else:
        raise InputError("frames: give a robot (URDF, shipped name or example-robot-data:NAME) or --scenario FILE")
    if args.q is not None:
        q, where = _parse_q(args.q, robot.nq, robot.name), "--q"
    print(f"robot {robot.name!r}: {len(robot.frame_names)} frames at q = {' '.join(f'{x:.6g}' for x in q)} ({where})")
    print("world placements; orientation roll pitch yaw: R = Rz(yaw) Ry(pitch) Rx(roll), the URDF's convention")
    print(frame_table(robot, q))
    return 0


def _cmd_export_html(args: argparse.Namespace) -> int:
    from .fileio import folder_lock, remove_temp_files
    from .results.result import SimulationResult
    from .visualization import export_html

    page = check_page(args.file, "FILE")
    files = OutputFiles(force=args.force, warn=_warn)
    files.claim(page, option="FILE")
    results = [SimulationResult.load(p) for p in args.run]
    _warn_incomplete(args.run)
    t0 = time.perf_counter()
    with folder_lock(page.parent, "dsc-sim export-html"):
        files.claim(page, option="FILE")  # again, under the lock
        remove_temp_files(page.parent, [page.name])
        path = export_html(results if len(results) > 1 else results[0], page, fps=args.fps, urdf=args.urdf)
        files.record(path)
    size = Path(path).stat().st_size
    print(f"wrote {path} ({size / 1e6:.2f} MB in {time.perf_counter() - t0:.1f} s)")
    return 0


def _warn_incomplete(runs: Sequence[str]) -> None:
    """One warning per folder whose last run set is marked "in progress" (interrupted or failed)."""
    from .fileio import IN_PROGRESS, run_state

    for folder in dict.fromkeys(Path(r).parent for r in runs):
        state = run_state(folder)
        if state is not None and state.get("state") == IN_PROGRESS:
            _warn(f"{str(folder)!r} holds an incomplete run (its {state.get('command', 'run')} did not finish)")


def _cmd_play(args: argparse.Namespace) -> int:
    from .results.result import SimulationResult
    from .visualization import LivePlayer
    from .visualization.server import LOOPBACK

    if args.zmq_url:
        check_zmq_url(args.zmq_url)
    results = [SimulationResult.load(p) for p in args.run]
    _warn_incomplete(args.run)
    if args.zmq_url and args.host:
        _warn("--host applies to a server dsc-sim starts; ignored with --zmq-url")
    with LivePlayer(zmq_url=args.zmq_url, host=args.host or LOOPBACK) as player:
        playback = player.show(results)
        player.play(loop=args.loop, speed=args.speed)
        length = playback.duration / args.speed
        what = f"looping {length:g} s" if args.loop else f"playing {length:g} s"
        print(f"meshcat viewer: {player.url}  ({what}; Ctrl-C stops)", flush=True)
        try:
            player.wait(timeout=args.timeout)
        except KeyboardInterrupt:
            pass
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    import shlex

    from .fileio import folder_lock
    from .sweep import SUMMARY_FILES, SweepProgress, format_table, load_sweep, run_sweep, write_summary

    sweep = load_sweep(args.file)
    out = check_folder(Path(args.out) if args.out else Path("results") / sweep.name)
    files = OutputFiles(force=args.force, warn=_warn)
    again = f"dsc-sim sweep {shlex.quote(str(args.file))} --out {shlex.quote(str(out))} --resume"
    with folder_lock(out, "dsc-sim sweep"):  # held through the summaries, too
        if not args.no_summary:
            files.claim(*(out / name for name in SUMMARY_FILES))
        # Built (if needed) once here, before the workers start; they inherit the choice
        # (the caller's own setting is put back after the sweep: main() may run in a program).
        caller_engine = os.environ.get("DSC_FRAMEWORK_ENGINE")
        os.environ["DSC_FRAMEWORK_ENGINE"] = _engine(args.engine, args.quiet)
        progress = SweepProgress(sys.stderr, enabled=not args.quiet)
        try:
            report = run_sweep(
                sweep,
                out,
                resume=args.resume,
                executor=args.executor,
                workers=args.workers,
                scheduler=args.scheduler,
                progress=progress,
            )
        except KeyboardInterrupt:  # before the sweep's own Ctrl-C handling took over
            print(f"dsc-sim: sweep interrupted; continue with: {again}", file=sys.stderr)
            return 130
        finally:
            progress.close()
            if caller_engine is None:
                os.environ.pop("DSC_FRAMEWORK_ENGINE", None)
            else:
                os.environ["DSC_FRAMEWORK_ENGINE"] = caller_engine
        print(report.line(), file=sys.stderr)
        if report.interrupted:
            left = f"; {report.abandoned} unfinished runs abandoned" if report.abandoned else ""
            print(
                f"dsc-sim: sweep interrupted: {report.recorded_before + report.done} of {report.total} runs are "
                f"recorded in {report.results}{left}; continue with: {again}",
                file=sys.stderr,
            )
            return 130
        if not args.no_summary:
            table, written = write_summary(sweep, out)
            files.record(*written)
            if not args.quiet:
                print(format_table(table))
                print(f"wrote {out}/ ({', '.join(p.name for p in written)})")
    return 0


def _substeps(text: str) -> int | str:
    """``--substeps``: "auto" or an integer >= 1."""
    if text == "auto":
        return text
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be 'auto' or an integer >= 1, got {text!r}")
    return n


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Help with each option's default (argparse's, when the option has one
    and its help does not already say it) and epilogs kept as written."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if any(action.default is v for v in (None, False, argparse.SUPPRESS)) or "default" in text:
            return text
        return super()._get_help_string(action)


RUN_EXAMPLES = """examples:
  dsc-sim run                                  the paper's scenario: DSC, SMC and CTC on the 4-DOF dual arm
  dsc-sim run examples/z1_reach.toml --out results/z1
  dsc-sim run --controller dsc,smc --duration 2 --path arc
  dsc-sim run examples/paper.toml --plant-load actual --no-html --engine python
  dsc-sim run --robot example-robot-data:ur5 --write-scenario ur5.toml   any robot, every setting from the model

exit status: 0 every controller tracked its reference; 1 a controller lost its track, diverged or
failed (every controller's files, the table, metrics.json, the figures and the page are written
all the same); 2 bad input (a scenario, an option, a file); 130 interrupted; 143 terminated."""

MAIN_EPILOG = """examples:
  dsc-sim run                                  the paper's scenario (DSC vs SMC vs CTC)
  dsc-sim run examples/dual_ur5_box.toml --out results/dual_ur5
  dsc-sim run --robot example-robot-data:panda      a zero-config run: the task chosen from the model
  dsc-sim check-model example-robot-data:panda
  dsc-sim check-reference examples/panda_circle.toml
  dsc-sim frames example-robot-data:so100
  dsc-sim export-html results/dsc.npz results/smc.npz page.html
  dsc-sim sweep examples/paper_gain_sweep.toml --workers 2

dsc-sim COMMAND --help shows a command's options and their defaults."""


class _RunHelp(argparse.Action):
    """``run --help``: the help, with the controllers that ``--controller`` may
    name for the scenario given before it (``run FILE --help``), else the paper's."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS, **kwargs: Any) -> None:
        super().__init__(option_strings, dest=dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, *_: Any) -> None:
        from .config import Scenario, load_scenario

        source = getattr(namespace, "scenario", None)
        try:
            scn = load_scenario(source) if source else Scenario()
            which = f"{source}" if source else "the paper's scenario"
            choices = f"--controller for {which}: {_choices_text(*_controller_choices(scn))}"
        except DSCError as err:
            choices = f"--controller: the scenario {source!r} cannot be read ({err})"
        parser.epilog = f"{RUN_EXAMPLES}\n\n{choices}"
        parser.print_help()
        parser.exit()


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="dsc-sim",
        description="Dynamic surface control of robots on Pinocchio.",
        epilog=MAIN_EPILOG,
        formatter_class=_HelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser(
        "run",
        help="run the paper's scenario, a scenario file, or any robot (--robot)",
        description="Run every controller of a scenario, print the comparison table, and write the runs,\n"
        "the figures, metrics.json and the playback page.",
        epilog=RUN_EXAMPLES,
        formatter_class=_HelpFormatter,
        add_help=False,
    )
    r.add_argument("-h", "--help", action=_RunHelp, help="show this help (with FILE first: its controllers) and exit")
    r.add_argument("scenario", nargs="?", help="scenario TOML file (default: the paper's scenario)")
    r.add_argument(
        "--robot",
        help="a zero-config run of this robot (URDF file, shipped name or example-robot-data:NAME): "
        "tool frame, start configuration, a small circle and every setting chosen from the model "
        "(docs/defaults.md)",
    )
    r.add_argument(
        "--frame", action="append", help="with --robot: a tool frame (repeat for several; default: by the rule)"
    )
    r.add_argument(
        "--write-scenario",
        metavar="FILE",
        help="write the scenario as run, every derived value included, to FILE.toml (dsc-sim run FILE repeats it)",
    )
    r.add_argument(
        "--controller",
        action="append",
        help="controller(s) to run, repeated or a comma list (default: the scenario's [controllers] run): "
        "a [controllers] run entry or table of the scenario, or a registry name "
        f"({', '.join(_registry_names())}); 'dsc-sim run FILE --help' lists FILE's",
    )
    r.add_argument("--path", choices=["line", "arc"], help="transport path")
    r.add_argument(
        "--initial",
        choices=RUN_INITIAL,
        help="initial state: on the reference, Table 1's theta(0) at rest (paper-literal), or at rest at q_initial",
    )
    r.add_argument("--duration", type=float, help="duration [s]")
    r.add_argument("--control-rate", type=float, help="control rate [Hz]")
    r.add_argument("--substeps", type=_substeps, help="RK4 steps per control period, or 'auto' (the default)")
    r.add_argument("--disturbance-scale", type=float, help="amplitude scale of the disturbance")
    r.add_argument(
        "--plant-load",
        choices=["actual", "reference", "contact"],
        help="the plant's load: a body held by frictional contacts (the scenario's default: contact), "
        "or the paper's model of it, from the tips' mean acceleration (actual) or the reference's (reference)",
    )
    r.add_argument("--out", default="results", help="output folder")
    r.add_argument("--html", help="playback HTML file (default: OUT/playback.html)")
    r.add_argument("--no-html", action="store_true", help="do not write the playback HTML")
    r.add_argument("--no-figures", action="store_true", help="do not draw the figures")
    r.add_argument("--force", action="store_true", help="replace files in OUT that dsc-sim did not write")
    r.add_argument("--quiet", action="store_true", help="print nothing")
    r.add_argument("--engine", choices=list(ENGINES), help=ENGINE_HELP)
    r.set_defaults(func=_cmd_run)

    c = sub.add_parser(
        "check-model",
        help="summarise a URDF and check the model identities",
        formatter_class=_HelpFormatter,
        epilog="examples:\n  dsc-sim check-model paper_dual_arm\n  dsc-sim check-model example-robot-data:tiago_no_hand"
        "\n  dsc-sim check-model my_arm.urdf --against mujoco\n\nexit status: 0 every identity holds; 1 one fails; "
        "2 bad input.",
    )
    c.add_argument("urdf", help="URDF file, shipped robot name, or example-robot-data:NAME")
    c.add_argument("--states", type=int, default=20, help="random states to check (default 20)")
    c.add_argument("--seed", type=int, default=0, help="random seed")
    c.add_argument("--free-flyer", action="store_true", help="put the robot on a free-flyer root joint")
    c.add_argument(
        "--against",
        choices=["mujoco"],
        help="compare M, bias forces, gravity and end-link Jacobians with another engine's (needs mujoco)",
    )
    c.add_argument(
        "--armature",
        action="append",
        metavar="JOINT=VALUE",
        help="a motor's reflected inertia [kg m^2] added to M's diagonal (repeat; VALUE alone: every joint)",
    )
    c.set_defaults(func=_cmd_check_model)

    cr = sub.add_parser(
        "check-reference", help="the tool Jacobian's conditioning and the joint-limit margins along a scenario's path"
    )
    cr.add_argument("scenario", help="scenario TOML file (its controllers are not built)")
    cr.add_argument("--rows", type=int, default=21, help="rows of the table, spread over the run (default 21)")
    cr.set_defaults(func=_cmd_check_reference)

    fr = sub.add_parser(
        "frames",
        help="every frame's world position and orientation at a configuration",
        formatter_class=_HelpFormatter,
        epilog="examples:\n  dsc-sim frames example-robot-data:so100\n"
        "  dsc-sim frames paper_dual_arm --q 0.1 0.2 0.3 0.4\n  dsc-sim frames --scenario examples/z1_reach.toml",
    )
    fr.add_argument("robot", nargs="?", help="URDF file, shipped robot name, or example-robot-data:NAME")
    fr.add_argument(
        "--q",
        nargs="+",
        help="configuration: nq numbers, a continuous joint as cos sin (default: neutral, or the scenario's q_seed)",
    )
    fr.add_argument("--scenario", help="scenario TOML file: its (controlled) robot at its q_seed")
    fr.add_argument("--free-flyer", action="store_true", help="put the robot on a free-flyer root joint")
    fr.set_defaults(func=_cmd_frames)

    e = sub.add_parser(
        "export-html",
        help="write a saved run's self-contained HTML playback",
        formatter_class=_HelpFormatter,
        epilog="examples:\n  dsc-sim export-html results/dsc.npz dsc.html\n"
        "  dsc-sim export-html results/dsc.npz results/smc.npz both.html --fps 60",
    )
    e.add_argument("run", nargs="+", help="saved run file(s) (.npz); several are drawn together")
    e.add_argument("file", help="HTML file to write (its name ends in .html)")
    e.add_argument("--force", action="store_true", help="replace FILE even if dsc-sim did not write it")
    e.add_argument("--fps", type=float, default=30.0, help="animation frames per second of motion")
    e.add_argument("--urdf", help="URDF to draw (default: the one stored in the run)")
    e.set_defaults(func=_cmd_export_html)

    pl = sub.add_parser(
        "play",
        help="live meshcat playback of saved runs",
        formatter_class=_HelpFormatter,
        epilog="examples:\n  dsc-sim play results/dsc.npz results/smc.npz --loop\n"
        "  dsc-sim play results/dsc.npz --speed 0.5",
    )
    pl.add_argument("run", nargs="+", help="saved run file(s) (.npz)")
    pl.add_argument("--loop", action="store_true", help="loop the animation")
    pl.add_argument("--speed", type=float, default=1.0, help="playback speed factor")
    pl.add_argument("--zmq-url", help="connect to a running meshcat server instead of starting one")
    pl.add_argument(
        "--host",
        help="address the viewer's web page listens on (default 127.0.0.1: this machine only; "
        "0.0.0.0: every network interface, anyone on the network can watch)",
    )
    pl.add_argument("--timeout", type=float, help="stop serving after this many seconds (default: until Ctrl-C)")
    pl.set_defaults(func=_cmd_play)

    sw = sub.add_parser(
        "sweep",
        help="many runs of a scenario (gains, disturbances, model mismatch) in parallel",
        formatter_class=_HelpFormatter,
        epilog="examples:\n  dsc-sim sweep examples/paper_gain_sweep.toml --workers 2\n"
        "  dsc-sim sweep examples/paper_montecarlo.toml --out results/mc --resume\n\n"
        "exit status: 0 done; 2 bad input; 130 interrupted (continue with --resume).",
    )
    sw.add_argument("file", help="sweep TOML file (format: docs/sweeps.md)")
    sw.add_argument("--out", help="output folder (default: results/<sweep name>)")
    sw.add_argument("--resume", action="store_true", help="continue a sweep: skip the runs already recorded")
    sw.add_argument("--executor", help="executor: local (default), dask, or inline (one run at a time in this process)")
    sw.add_argument("--workers", type=int, help="worker processes (0 = every core); overrides the file's")
    sw.add_argument("--scheduler", help="dask scheduler address (tcp://host:port); default: a LocalCluster")
    sw.add_argument("--no-summary", action="store_true", help="do not write the summary tables and plots")
    sw.add_argument("--force", action="store_true", help="replace summary files in OUT that dsc-sim did not write")
    sw.add_argument("--quiet", action="store_true", help="no progress bar or table (the one-line summary stays)")
    sw.add_argument("--engine", choices=list(ENGINES), help=ENGINE_HELP)
    sw.set_defaults(func=_cmd_sweep)

    b = sub.add_parser(
        "build-native",
        help="compile the native plant step now (it is otherwise built on first use)",
        formatter_class=_HelpFormatter,
    )
    b.add_argument("--force", action="store_true", help="rebuild even if it is cached")
    b.set_defaults(func=_cmd_build_native)
    return p


#: Longest error message printed [characters] (our choice: two or three lines of a terminal);
#: a longer one keeps its start and its end (the advice).
MESSAGE_MAX = 400


def _one_line(message: str) -> str:
    """A message on one line, at most :data:`MESSAGE_MAX` characters."""
    text = " ".join(str(message).split())
    if len(text) <= MESSAGE_MAX:
        return text
    return text[: MESSAGE_MAX - 150] + " [...] " + text[-140:]


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that the block being run unwinds
    as for Ctrl-C: the atomic writers remove their temporary files, the
    folder lock is released, the run set stays marked "in progress"."""


def _on_sigterm(signum: int, frame: Any) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a second SIGTERM ends the process at once
    raise Terminated


def _show_warning(message: Any, category: Any, filename: str, lineno: int, file: Any = None, line: Any = None) -> None:
    """Warnings not caught by a command, as ``dsc-sim: warning: ...`` lines."""
    _warn(_one_line(str(message)))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``dsc-sim``; returns the exit status: 0, 1 (check-model:
    an identity fails), 2 (an error, printed in one line), 3 (an unexpected
    failure inside dsc-sim: its type and message in one line; set
    ``DSC_SIM_TRACEBACK=1`` to see the traceback), 130 (Ctrl-C), 143 (SIGTERM)."""
    parser = _parser()
    args = parser.parse_args(argv)
    old_term = None
    try:
        old_term = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread (main() called from a thread): no handler
        pass
    old_show = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        return int(args.func(args))
    except DSCError as err:
        print(f"dsc-sim: error: {_one_line(str(err))}", file=sys.stderr)
        return 2
    except OSError as err:  # a file system refusal the checks could not foresee (disk full, a race ...)
        where = f" {err.filename!r}" if err.filename else ""
        print(f"dsc-sim: error: cannot write or read{where}: {_one_line(err.strerror or str(err))}", file=sys.stderr)
        return 2
    except MemoryError:
        print("dsc-sim: error: out of memory: the inputs ask for more memory than this machine has", file=sys.stderr)
        return 2
    except Terminated:
        print("dsc-sim: terminated (SIGTERM)", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("dsc-sim: interrupted", file=sys.stderr)
        return 130
    except Exception as err:
        if os.environ.get("DSC_SIM_TRACEBACK"):
            raise
        print(
            f"dsc-sim: internal error: {type(err).__name__}: {_one_line(str(err))} "
            "(set DSC_SIM_TRACEBACK=1 for the traceback)",
            file=sys.stderr,
        )
        return 3
    finally:
        warnings.showwarning = old_show
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
