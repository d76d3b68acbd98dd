"""Cross-check Pinocchio on the shipped URDF against the paper's closed-form
appendix (errata of docs/paper.md corrected) at random states, and show what the
printed c11/c31 would do to the power balance q'^T (Mdot q' / 2 - C q') = 0.

    python examples/appendix_crosscheck.py [--states N] [--seed S]
"""

from __future__ import annotations

import argparse

import numpy as np

from dsc_framework import RobotModel, urdf_path
from dsc_framework.verify import appendix as ap


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=300, help="random states (default 300)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    robot = RobotModel.from_urdf(urdf_path())
    rng = np.random.default_rng(args.seed)
    err = {"M": 0.0, "C q'": 0.0, "J^T F": 0.0}
    power = {"corrected": 0.0, "printed": 0.0}
    for _ in range(args.states):
        q, v, F = rng.uniform(-np.pi, np.pi, 4), rng.uniform(-3, 3, 4), rng.uniform(-40, 40, 4)
        err["M"] = max(err["M"], np.abs(robot.mass_matrix(q) - ap.mass_matrix(q)).max())
        err["C q'"] = max(err["C q'"], np.abs(robot.coriolis_matrix(q, v) @ v - ap.coriolis_vector(q, v)).max())
        # F = [F1, Fs1y, F2, Fs2y]: the load pushes tip 1 with (+F1, -Fs1y), tip 2 with (-F2, -Fs2y).
        wrenches = {"arm1_tip": [F[0], -F[1], 0.0], "arm2_tip": [-F[2], -F[3], 0.0]}
        jtf = np.abs(robot.wrench_torque(q, wrenches) - ap.interaction_torque(q, F)).max()
        err["J^T F"] = max(err["J^T F"], jtf)
        Mdot = ap.mass_matrix_derivative(q, v)
        for kind, printed in (("corrected", False), ("printed", True)):
            residual = abs(v @ (0.5 * Mdot @ v - ap.coriolis_vector(q, v, printed=printed)))
            power[kind] = max(power[kind], residual)
    print(f"Pinocchio vs the appendix over {args.states} random states (largest absolute difference):")
    for name, e in err.items():
        print(f"  {name:6s} {e:.2e}")
    print("power balance |q'^T (Mdot q'/2 - C q')| [W], largest:")
    print(f"  corrected c11/c31 {power['corrected']:.2e}   printed c11/c31 {power['printed']:.3g}")
    return 0 if max(err.values()) < 1e-9 and power["corrected"] < 1e-9 else 1


if __name__ == "__main__":
    raise SystemExit(main())
