"""Run a scenario file headless and print one line per controller: the shared
body of the example scripts (``planar_3link.py``, ``panda_circle.py``,
``dual_ur5_box.py``), usable on any scenario file too:

    python examples/headless.py examples/panda_circle.toml [--duration S] [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from dsc_framework import DSCError
from dsc_framework.config import load_scenario, prepare, run


def main(scenario: Path | None = None, argv: list[str] | None = None, description: str | None = None) -> int:
    """Run ``scenario`` (or the file named on the command line); exit status 0, or 2 on a clear error."""
    parser = argparse.ArgumentParser(
        description=description or __doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    if scenario is None:
        parser.add_argument("scenario", type=Path, help="scenario TOML file")
    parser.add_argument("--duration", type=float, help="shorter run [s] (a multiple of the control period)")
    parser.add_argument("--out", type=Path, help="folder for the runs (.npz)")
    args = parser.parse_args(argv)
    try:
        scn = load_scenario(scenario or args.scenario)
        if args.duration:
            scn = scn.with_options(simulation={"duration": args.duration})
        prepared = prepare(scn)
        model = prepared.model
        load = f", load {scn.load.mass:g} kg" if prepared.grasp is not None else ""
        print(
            f"{model.name}: nv = {model.nv} (locked: {', '.join(prepared.locked) or 'none'}), "
            f"{scn.simulation.duration:g} s"
            f"{load}, torque limits {prepared.torque_limit}"
        )
        for name in scn.controllers.run:
            res = run(prepared, name)
            e = np.abs(res.joint_error)
            line = (
                f"  {name}: max joint error {1e3 * e.max():7.3f} mrad (final {1e3 * e[-1].max():.3f}), "
                f"max tool error {1e3 * np.nanmax(res.tip_error):6.3f} mm, peak torque {np.abs(res.tau).max():6.1f} N m"
            )
            if prepared.torque_limit is not None:
                clipped = np.mean(np.any(np.abs(res.tau) > prepared.torque_limit, axis=1))
                line += f", saturated ticks {100 * clipped:.1f} %"
            held = res.grasp_active
            if held.any():
                normal = np.linalg.norm(res.contact_forces[held], axis=-1).max()
                line += f", largest contact force {normal:5.1f} N, friction use {res.friction_use[held].max():.3f}"
            print(line)
            if args.out:
                res.save(args.out / f"{name}.npz")
    except DSCError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
