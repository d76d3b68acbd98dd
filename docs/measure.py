"""Re-measure every figure that README.md quotes, and write them to
docs/measured.md (run before a release: ``python docs/measure.py``).

What it measures, each by running the shipped command in a subprocess:

* the paper's default run (``dsc-sim run``, the contact plant): the printed
  table, the wall time of each controller, the playback page's size; and the
  tables of ``--plant-load actual`` and ``reference`` (the paper's model of the load);
* the native module's compile time (``dsc-sim build-native --force`` into an
  empty cache folder);
* the 100-run Monte Carlo (``dsc-sim sweep examples/paper_montecarlo.toml``);
* the contact plant's 4 s DSC run with the load held (safety 1.5), on both engines;
* optionally (``--tests``) the quick test suite's time, warm and on a cold cache.

It also redraws the figures README.md shows (``docs/img/``): the paper's
figures from the ``--plant-load actual`` run, ``contact_forces.png`` from the
default run, and ``lyapunov.png`` from a DSC run that starts off the reference
(Table 1's theta(0) at rest, no disturbance), where V's decrease shows.

Times are wall-clock on the machine it runs on; the page says which.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _cmd(name: str) -> str:
    found = BIN / name
    return str(found) if found.exists() else name


def timed(args: list[str], env: dict[str, str] | None = None) -> tuple[float, str]:
    """Run ``args`` from the project's root; (seconds, stdout). Fails loudly."""
    t0 = time.perf_counter()
    proc = subprocess.run(args, cwd=ROOT, env={**os.environ, **(env or {})}, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed (rc {proc.returncode}):\n{proc.stderr[-2000:]}")
    return wall, proc.stdout


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "measured.md"), help="the page to write")
    parser.add_argument("--tests", action="store_true", help="also time the test suite (minutes)")
    args = parser.parse_args(argv)
    lines = [
        "# Measured figures",
        "",
        f"Made by `python docs/measure.py` on {time.strftime('%Y-%m-%d')}, "
        f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}.",
        "",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        wall, _ = timed([_cmd("dsc-sim"), "build-native", "--force"], {"DSC_FRAMEWORK_CACHE": str(cache)})
        lines += [f"* native module compile (empty cache): {wall:.0f} s", ""]
        env = {"DSC_FRAMEWORK_CACHE": str(cache)}
        out = Path(tmp) / "run"
        wall, table = timed([_cmd("dsc-sim"), "run", "--out", str(out)], env)
        metrics = json.loads((out / "metrics.json").read_text())
        page = out / "playback.html"
        lines += [
            "## `dsc-sim run` (the paper's scenario, the default contact plant)",
            "",
            "```",
            table.rstrip(),
            "```",
            "",
        ]
        img = ROOT / "docs" / "img"
        shutil.copyfile(out / "contact_forces.png", img / "contact_forces.png")
        walls = {name: m.get("wall_time_s") for name, m in metrics["controllers"].items()}
        lines += [
            f"* whole command: {wall:.1f} s (three runs, figures, page)",
            "* one 4 s run: " + ", ".join(f"{k} {v:.2f} s" for k, v in walls.items() if v is not None),
            f"* playback page: {page.stat().st_size / 1e6:.2f} MB" if page.exists() else "* playback page: not written",
            "",
        ]
        # The paper's own model of the load: its figures come from this run.
        for mode in ("actual", "reference"):
            dest = Path(tmp) / mode
            extra = [] if mode == "actual" else ["--no-figures"]
            _, table = timed(
                [_cmd("dsc-sim"), "run", "--plant-load", mode, "--no-html", *extra, "--out", str(dest)], env
            )
            lines += [f"## `dsc-sim run --plant-load {mode}`", "", "```", table.rstrip(), "```", ""]
        for name in ("fig3_disturbance", "fig4_joints", "fig5_tip_paths", "torques", "errors", "friction_use"):
            shutil.copyfile(Path(tmp) / "actual" / f"{name}.png", img / f"{name}.png")
        off = Path(tmp) / "off"
        args_off = ["--controller", "dsc", "--initial", "paper-literal", "--disturbance-scale", "0", "--no-html"]
        timed([_cmd("dsc-sim"), "run", *args_off, "--plant-load", "actual", "--out", str(off), "--quiet"], env)
        shutil.copyfile(off / "lyapunov.png", img / "lyapunov.png")
        sweep = ROOT / "examples" / "paper_montecarlo.toml"
        if sweep.exists():
            wall, _ = timed([_cmd("dsc-sim"), "sweep", str(sweep), "--out", str(Path(tmp) / "mc"), "--quiet"], env)
            lines += [f"* Monte Carlo `{sweep.relative_to(ROOT)}`: {wall:.1f} s", ""]
        held = Path(tmp) / "held.toml"
        held.write_text('[load]\nsafety = 1.5\n\n[controllers]\nrun = ["dsc"]\n')
        for engine in ("native", "python"):
            dest = Path(tmp) / f"held-{engine}"
            timed(
                [
                    _cmd("dsc-sim"),
                    "run",
                    str(held),
                    "--engine",
                    engine,
                    "--no-html",
                    "--no-figures",
                    "--out",
                    str(dest),
                    "--quiet",
                ],
                env,
            )
            m = json.loads((dest / "metrics.json").read_text())["controllers"]["dsc"]
            lines += [
                f"* the contact plant, 4 s DSC run with the load held (safety 1.5), {engine} engine: "
                f"{m['wall_time_s']:.2f} s (slip {m['max_load_slip_m']:.2g} m)",
            ]
        lines.append("")
        if args.tests:
            py = sys.executable
            cold, _ = timed(
                [py, "-m", "pytest", "-q", "-p", "no:cacheprovider"], {"DSC_FRAMEWORK_CACHE": str(Path(tmp) / "c2")}
            )
            warm, _ = timed(
                [py, "-m", "pytest", "-q", "-p", "no:cacheprovider"], {"DSC_FRAMEWORK_CACHE": str(Path(tmp) / "c2")}
            )
            lines += [f"* test suite: {cold:.0f} s on a cold native cache, {warm:.0f} s warm", ""]
    Path(args.out).write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
