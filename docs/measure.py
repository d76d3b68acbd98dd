"""Re-measure every figure that README.md quotes, and write them to
docs/measured.md (run before a release: ``python docs/measure.py``).

What it measures, each by running the shipped command in a subprocess:

* the paper's default run (``dsc-sim run``): the printed table, the wall time of
  each controller, the playback page's size;
* the native module's compile time (``dsc-sim build-native --force`` into an
  empty cache folder);
* the 100-run Monte Carlo (``dsc-sim sweep examples/paper_montecarlo.toml``);
* the contact plant's 4 s DSC run (``--plant-load contact``, the Python engine);
* optionally (``--tests``) the quick test suite's time, warm and on a cold cache.

It also redraws the figures README.md shows (``docs/img/``): those of the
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
        out = Path(tmp) / "run"
        wall, table = timed([_cmd("dsc-sim"), "run", "--out", str(out)], {"DSC_FRAMEWORK_CACHE": str(cache)})
        metrics = json.loads((out / "metrics.json").read_text())
        page = out / "playback.html"
        lines += ["## `dsc-sim run` (the paper's scenario)", "", "```", table.rstrip(), "```", ""]
        img = ROOT / "docs" / "img"
        for name in ("fig3_disturbance", "fig4_joints", "fig5_tip_paths", "torques", "errors", "friction_use"):
            shutil.copyfile(out / f"{name}.png", img / f"{name}.png")
        off = Path(tmp) / "off"
        args_off = ["--controller", "dsc", "--initial", "paper-literal", "--disturbance-scale", "0", "--no-html"]
        timed([_cmd("dsc-sim"), "run", *args_off, "--out", str(off), "--quiet"], {"DSC_FRAMEWORK_CACHE": str(cache)})
        shutil.copyfile(off / "lyapunov.png", img / "lyapunov.png")
        walls = {name: m.get("wall_time_s") for name, m in metrics["controllers"].items()}
        lines += [
            f"* whole command: {wall:.1f} s (three runs, figures, page)",
            "* one 4 s run: " + ", ".join(f"{k} {v:.2f} s" for k, v in walls.items() if v is not None),
            f"* playback page: {page.stat().st_size / 1e6:.2f} MB" if page.exists() else "* playback page: not written",
            "",
        ]
        sweep = ROOT / "examples" / "paper_montecarlo.toml"
        if sweep.exists():
            wall, _ = timed(
                [_cmd("dsc-sim"), "sweep", str(sweep), "--out", str(Path(tmp) / "mc"), "--quiet"],
                {"DSC_FRAMEWORK_CACHE": str(cache)},
            )
            lines += [f"* Monte Carlo `{sweep.relative_to(ROOT)}`: {wall:.1f} s", ""]
        wall, _ = timed(
            [_cmd("dsc-sim"), "run", "--plant-load", "contact", "--controller", "dsc", "--no-html", "--no-figures"]
            + ["--out", str(Path(tmp) / "contact"), "--quiet"],
            {"DSC_FRAMEWORK_CACHE": str(cache)},
        )
        contact = json.loads((Path(tmp) / "contact" / "metrics.json").read_text())["controllers"]["dsc"]
        lines += [f"* the contact plant, 4 s DSC run (Python engine): {contact['wall_time_s']:.1f} s", ""]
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
