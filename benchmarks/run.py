"""The benchmark suite: ``python benchmarks/run.py [--quick] [--json FILE]``.

Prints a readable table and, with ``--json``, writes the figures as JSON
(atomically). Exit status 1 if a baseline disagrees with the project on the
tracking errors (the race would not be fair); speed never fails the run.

``--one CONTROLLER:MODE`` runs only one paper scenario (e.g. ``dsc:actual``), for
profiling: ``python -m cProfile -s tottime benchmarks/run.py --one dsc:actual``
(the whole process, ``prepare`` included), or ``--one dsc:actual --profile``
(cProfile of the ``run`` call alone, the top 15 functions by own time).

See ``benchmarks/README.md`` for what each figure means.
"""

from __future__ import annotations

import argparse
import cProfile
import datetime as _dt
import json
import os
import platform
import pstats
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

_HERE = Path(__file__).resolve().parent
if str(_HERE) not in sys.path:  # the helper modules beside this script
    sys.path.insert(0, str(_HERE))

import mujoco_baseline  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
import suite  # noqa: E402
from report import format_report  # noqa: E402

from dsc_framework.config import Scenario, SimulationSection, prepare, run  # noqa: E402
from dsc_framework.fileio import atomic_write_text  # noqa: E402


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=_HERE, capture_output=True, text=True, timeout=10
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=_HERE,
            capture_output=True,
            text=True,
            timeout=10,
        )
        return out.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "") if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def metadata(quick: bool, settings: suite.Settings) -> dict[str, Any]:
    """Where and when the figures were taken."""
    return {
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "quick": quick,
        "settings": suite.settings_dict(settings),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu": _cpu(),
        "cpu_count": os.cpu_count(),
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "mujoco": mujoco_baseline.mujoco.__version__ if mujoco_baseline.available() else None,
        "commit": _commit(),
    }


def collect(settings: suite.Settings, quick: bool, log: Any = print) -> dict[str, Any]:
    """Run every section; the JSON report's data."""
    data: dict[str, Any] = {"meta": metadata(quick, settings)}
    t0 = time.perf_counter()
    log("paper scenario and baselines ...")
    data.update(suite.paper_and_baselines(settings, log))
    log("tick costs ...")
    data["ticks"] = suite.tick_costs(settings, log)
    log("micro benchmarks ...")
    data["micro"] = suite.micro(settings)
    log("scaling ...")
    data["scaling"] = suite.scaling(settings)
    log("durations ...")
    data["durations"] = suite.durations(settings)
    data["ok"] = all(c["ok"] for c in data["agreement"])
    data["meta"]["suite_wall_s"] = time.perf_counter() - t0
    return data


def _one(spec: str, duration: float, profile: bool = False) -> int:
    """One paper scenario run (``CONTROLLER:MODE``), timed, optionally profiled."""
    ctrl, _, mode = spec.partition(":")
    p = prepare(Scenario(simulation=SimulationSection(plant_load=mode or "actual", duration=duration)))
    profiler = cProfile.Profile() if profile else None
    t0 = time.perf_counter()
    if profiler is not None:
        profiler.enable()
    res = run(p, ctrl)
    if profiler is not None:
        profiler.disable()
    wall = time.perf_counter() - t0
    if profiler is not None:
        pstats.Stats(profiler, stream=sys.stdout).sort_stats("tottime").print_stats(15)
    print(
        f"{ctrl} / {mode or 'actual'}: {duration:g} s simulated in {wall:.3f} s "
        f"(real-time x {duration / wall:.2f}), max |e| = {np.max(np.abs(res.q - res.q_ref)):.3g} rad"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short durations, one repeat (a few seconds)")
    parser.add_argument("--json", metavar="FILE", help="write the figures as JSON to FILE (atomically)")
    parser.add_argument("--repeats", type=int, help="repeats of every whole run (best of them is reported)")
    parser.add_argument("--one", metavar="CONTROLLER:MODE", help="run one paper scenario only (for profiling)")
    parser.add_argument("--profile", action="store_true", help="with --one: cProfile the run, top 15 by own time")
    args = parser.parse_args(argv)
    settings = suite.QUICK if args.quick else suite.FULL
    if args.repeats is not None:
        if args.repeats < 1:
            parser.error("--repeats must be >= 1")
        settings = suite.Settings(
            **{**suite.settings_dict(settings), "repeats": args.repeats, "durations": settings.durations}
        )
    if args.profile and not args.one:
        parser.error("--profile needs --one CONTROLLER:MODE")
    if args.one:
        return _one(args.one, settings.paper_duration, args.profile)

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    data = collect(settings, args.quick, log)
    print(format_report(data))
    if args.json:
        atomic_write_text(args.json, json.dumps(data, indent=2) + "\n")
        print(f"\nwrote {args.json}")
    return 0 if data["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
