"""Two UR5 arms composed into one model carry a box by friction:
``examples/dual_ur5_box.toml`` run headless, one line per controller.

    python examples/dual_ur5_box.py [--duration S] [--out DIR]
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
        print(f"{prepared.model.name}: nv = {prepared.model.nv}, {scn.duration:g} s, load {scn.load_mass:g} kg")
        for name in scn.controllers:
            res = run(prepared, name)
            held = res.grasp_active
            normal = np.linalg.norm(res.contact_forces[held], axis=-1).max() if held.any() else 0.0
            print(
                f"  {name}: max joint error {1e3 * np.abs(res.q - res.q_ref).max():7.3f} mrad, "
                f"max tip error {1e3 * np.nanmax(res.tip_error):6.3f} mm, "
                f"peak torque {np.abs(res.tau).max():6.1f} N m, "
                f"largest contact force {normal:5.1f} N, friction use {res.friction_use.max():.3f}"
            )
            if args.out:
                res.save(args.out / f"{name}.npz")
    except DSCError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
