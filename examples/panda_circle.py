"""The Franka Panda tracking a task-space circle with DSC, SMC and CTC:
``examples/panda_circle.toml`` run headless, one line per controller
(needs the optional example-robot-data: pip install 'dsc_framework[robots]').

    python examples/panda_circle.py [--duration S] [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from dsc_framework import DSCError
from dsc_framework.scenario import load_scenario, prepare, run

SCENARIO = Path(__file__).with_suffix(".toml")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, help="shorter run [s] (a multiple of the control period)")
    parser.add_argument("--out", type=Path, help="folder for the runs (.npz)")
    args = parser.parse_args(argv)
    try:
        scn = load_scenario(SCENARIO)
        if args.duration:
            scn = scn.with_options(duration=args.duration)
        prepared = prepare(scn)
        model = prepared.model
        print(
            f"{model.name}: nv = {model.nv} (locked: {', '.join(prepared.locked) or 'none'}), {scn.duration:g} s, "
            f"torque limits {prepared.torque_limit}"
        )
        for name in scn.controllers:
            res = run(prepared, name)
            e = np.abs(res.q - res.q_ref)
            clipped = (
                np.mean(np.any(np.abs(res.tau) > prepared.torque_limit, axis=1))
                if prepared.torque_limit is not None
                else 0
            )
            print(
                f"  {name}: max joint error {1e3 * e.max():7.3f} mrad (final {1e3 * e[-1].max():.3f}), "
                f"max tool error {1e3 * np.nanmax(res.tip_error):6.3f} mm, "
                f"peak torque {np.abs(res.tau).max():5.1f} N m, "
                f"saturated ticks {100 * clipped:.1f} %"
            )
            if args.out:
                res.save(args.out / f"{name}.npz")
    except DSCError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
