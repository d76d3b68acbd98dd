"""The speed figures: measures them with the benchmark suite and writes the record
``docs/records/bench.json``, from which :func:`render` makes README's speed tables.

    python docs/bench.py                 # measure (best of 3) and write the record
    python docs/bench.py --repeats 5     # best of 5
    python docs/bench.py --quick         # short runs, one repeat (a check, not figures to publish)
    python docs/bench.py --render        # print the tables of the existing record

What is measured (``benchmarks/suite.py``; ``benchmarks/README.md`` says what
each figure means): the paper's 4 s runs per plant load and controller in
three variants — ``native`` (the default: the compiled loop for the built-in
controllers), ``native_python_loop`` (the native plant under the Python tick
loop, what a user's controller gets) and ``python`` — raced repeat by repeat
against the naive Pinocchio loop (``benchmarks/plain.py``) and the MuJoCo peer
(``benchmarks/mujoco_baseline.py``) in the same process; and the cost of one
tick of the DSC run (the compiled loop, the Python loop, the plant's period, the
Python controller's calls). Wall times move with the machine's load; the ratios
are measured side by side, so they move less.

The tables are the blocks ``gen:bench.speed``, ``gen:bench.peers`` and
``gen:bench.ticks`` (the published-figures convention of the project's docs).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
RECORD = HERE / "records" / "bench.json"
BENCH = HERE.parent / "benchmarks"

#: The plant load modes of the speed table, as README names them.
MODES = {
    "actual": 'plant load "actual"',
    "reference": 'plant load "reference"',
    "contact": 'plant load "contact" (the default), the paper\'s squeeze',
    "contact_held": 'plant load "contact", held (safety 1.5)',
}
VARIANTS = {"native": "native, compiled loop", "native_python_loop": "native, Python loop", "python": "python"}
PEERS = {
    ("plain", "actual"): 'naive Pinocchio loop (benchmarks/plain.py), "actual"',
    ("plain", "reference"): 'naive Pinocchio loop, "reference"',
    ("mujoco", "reference"): 'MuJoCo RK4 plant + the DSC in Python, "reference"',
}
TICKS = {
    "compiled_tick_us": "compiled loop: the whole tick",
    "compiled_controller_us": "compiled loop: the controller (law, inverse dynamics, advance)",
    "compiled_plant_us": "compiled loop: the plant's period",
    "compiled_loop_overhead_us": "compiled loop: its own overhead",
    "python_loop_tick_us": "Python loop (native plant): the whole tick",
    "python_controller_us": "Python loop: the controller's calls",
    "python_plant_us": "Python loop: the plant's period, called from Python",
    "python_loop_overhead_us": "Python loop: its own overhead",
}


def _bench_modules() -> tuple[Any, Any]:
    if str(BENCH) not in sys.path:
        sys.path.insert(0, str(BENCH))
    import run as bench_run
    import suite

    return bench_run, suite


def record(data: dict[str, Any], command: str) -> dict[str, Any]:
    """The record of a measurement: ``data`` has the suite's ``meta``, ``paper``,
    ``baselines``, ``agreement`` and ``ticks`` sections."""
    figures: dict[str, Any] = {}
    for mode, sec in data["paper"].items():
        for variant, rows in sec["engines"].items():
            for ctrl, r in rows.items():
                key = f"paper.{mode}.{variant}.{ctrl}"
                figures[f"{key}.wall_s"] = r["wall_s"]
                figures[f"{key}.real_time_factor"] = r["real_time_factor"]
                figures[f"{key}.tick_us"] = r["tick_us"]
        for name in ("engine_difference_rad", "loop_difference_rad"):
            if sec.get(name):
                figures[f"paper.{mode}.{name}"] = max(sec[name].values())
    for (peer, mode), _ in PEERS.items():
        r = data["baselines"].get(peer, {}).get(mode)
        if not r:
            continue
        key = f"peer.{peer}.{mode}"
        figures[f"{key}.wall_s"] = r["wall_s"]
        for name, x in r.items():
            if name.startswith("speedup_") or name.startswith("target_"):
                figures[f"{key}.{name}"] = x
    figures["agreement_ok"] = all(c["ok"] for c in data["agreement"])
    for mode, row in data.get("ticks", {}).items():
        if isinstance(row, dict):
            for name, x in row.items():
                figures[f"ticks.{mode}.{name}"] = x
    meta = data["meta"]
    return {
        "meta": {
            "command": command,
            "date": meta.get("date", _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")),
            "machine": f"{meta.get('cpu')} ({meta.get('cpu_count')} CPUs), {meta.get('platform')}",
            "engine": "native" if "native" in next(iter(data["paper"].values()))["engines"] else "python",
            "repeats": meta.get("settings", {}).get("repeats"),
            "duration_s": meta.get("settings", {}).get("paper_duration"),
            "commit": meta.get("commit"),
            "versions": {k: meta.get(k) for k in ("python", "numpy", "pinocchio", "mujoco")},
        },
        "figures": figures,
    }


def _ms(wall: float) -> str:
    return f"{wall:.2f} s" if wall >= 1 else f"{1e3 * wall:.3g} ms"


def _x(x: float) -> str:
    return f"{x:.0f}x" if x >= 100 else f"{x:.3g}x"


def render(rec: dict[str, Any]) -> dict[str, str]:
    """README's speed tables from a record: block name -> markdown."""
    f = rec["figures"]
    duration = rec["meta"].get("duration_s") or 4.0
    variants = [v for v in VARIANTS if f"paper.actual.{v}.dsc.wall_s" in f]
    lines = [
        f"| {duration:g} s paper run, DSC | " + " | ".join(VARIANTS[v] for v in variants) + " |",
        "|---|" + "---|" * len(variants),
    ]
    for mode, label in MODES.items():
        cells = []
        for v in variants:
            key = f"paper.{mode}.{v}.dsc"
            if f"{key}.wall_s" in f:
                cells.append(f"{_ms(f[key + '.wall_s'])} ({_x(f[key + '.real_time_factor'])} real time)")
            else:
                cells.append("-")
        if any(c != "-" for c in cells):
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
    speed = "\n".join(lines)

    lines = [
        "| peer, same process (DSC) | peer | compiled loop is | Python loop (native plant) is | aim |",
        "|---|---|---|---|---|",
    ]
    for (peer, mode), label in PEERS.items():
        key = f"peer.{peer}.{mode}"
        if f"{key}.wall_s" not in f:
            continue
        native = f.get(f"{key}.speedup_native")
        loop = f.get(f"{key}.speedup_native_python_loop")
        target = f.get(f"{key}.target_speedup")
        aim = "-" if target is None else f"{target:g}x: {'met' if f[key + '.target_met'] else 'not met'}"
        lines.append(
            f"| {label} | {_ms(f[key + '.wall_s'])} | "
            + (f"{_x(native)} faster" if native is not None else "-")
            + " | "
            + (f"{_x(loop)} faster" if loop is not None else "-")
            + f" | {aim} |"
        )
    peers = "\n".join(lines)

    modes = [m for m in ("actual", "reference") if f"ticks.{m}.compiled_tick_us" in f]
    lines = [
        "| one tick of the DSC run [us] | " + " | ".join(f'"{m}"' for m in modes) + " |",
        "|---|" + "---|" * len(modes),
    ]
    for name, label in TICKS.items():
        lines.append(f"| {label} | " + " | ".join(f"{f[f'ticks.{m}.{name}']:.2f}" for m in modes) + " |")
    ticks = "\n".join(lines)
    return {"speed": speed, "peers": peers, "ticks": ticks}


def measure(quick: bool, repeats: int | None) -> dict[str, Any]:
    """The suite's paper runs, peers and tick costs (benchmarks/suite.py)."""
    bench_run, suite = _bench_modules()
    settings = suite.QUICK if quick else suite.FULL
    if repeats is not None:
        settings = suite.Settings(
            **{**suite.settings_dict(settings), "repeats": repeats, "durations": settings.durations}
        )

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    data: dict[str, Any] = {"meta": bench_run.metadata(quick, settings)}
    data.update(suite.paper_and_baselines(settings, log))
    data["ticks"] = suite.tick_costs(settings, log)
    return data


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs, one repeat")
    parser.add_argument("--repeats", type=int, help="repeats of every run (best of them)")
    parser.add_argument("--render", action="store_true", help="print the tables of the existing record")
    parser.add_argument("--out", default=str(RECORD), help=f"the record to write (default {RECORD})")
    args = parser.parse_args(argv)
    if args.render:
        for name, text in render(json.loads(Path(args.out).read_text())).items():
            print(f"<!-- gen:bench.{name}:begin -->\n{text}\n<!-- gen:bench.{name}:end -->\n")
        return 0
    command = (
        "python docs/bench.py"
        + (" --quick" if args.quick else "")
        + (f" --repeats {args.repeats}" if args.repeats else "")
    )
    rec = record(measure(args.quick, args.repeats), command)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    from dsc_framework.fileio import atomic_write_text

    atomic_write_text(out, json.dumps(rec, indent=2) + "\n")
    for name, text in render(rec).items():
        print(f"{name}:\n{text}\n")
    print(f"wrote {out}")
    return 0 if rec["figures"]["agreement_ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
