"""The adaptive controllers under model mismatch (docs/adaptive_study.md).

Runs the sweep examples/adaptive_mismatch.toml in this process (each run once,
through :func:`dsc_framework.sweep.simulate_run`, so that the whole result and
the controllers' estimates are at hand), writes the record
docs/records/adaptive_study.json, rewrites its blocks (the table of
docs/adaptive_study.md, ``gen:adaptive_study.table``, and README's,
``gen:adaptive_study.readme``) and marked figures (docs/published.py), and
draws docs/img/adaptive_mismatch.png::

    python docs/adaptive_study.py            # the time it takes: the record's meta.wall_s
    python docs/adaptive_study.py --out other.png

The figures per run (our choices):

* |e|: the joint error norm |q - q_ref| (2-norm over the joints) at the
  control ticks of the transport, t in [2, 4] s; its median and 90th percentile
  over those ticks;
* the max tip error during the transport (t >= 2 s);
* the torque total variation sum_k |u_k+1 - u_k|, summed over the joints, over the whole run;
* the estimates at the end: Slotine-Li's load-mass estimate p_hat (the plant's
  load over the nominal one; true value 1.5) and its link masses' sum over the
  nominal sum (true value 1.3); the RBF network's weight norm |W_hat|_F;
* the check of tests/control/test_adaptive.py: each adaptive controller's RMS joint
  error after t = 1 s (the max over the joints) without disturbance, over the
  same run with gamma = 0.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import published  # noqa: E402  (docs/published.py, beside this script)

from dsc_framework.fileio import atomic_path  # noqa: E402
from dsc_framework.results.metrics import max_tip_error, rms_joint_error, torque_total_variation  # noqa: E402
from dsc_framework.sweep import RunSpec, load_sweep, simulate_run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "examples" / "adaptive_mismatch.toml"
FIGURE = ROOT / "docs" / "img" / "adaptive_mismatch.png"
TRANSPORT = (2.0, 4.0)  # [s] the transport: from the grasp start (eq. 25-26, docs/paper.md#reference) to the end
ADAPTIVE = ("adaptive", "rbf_dsc")


def label(spec: RunSpec) -> str:
    """The controller's name, with the RBF network's sigma when it is not the default."""
    sigma = spec.gains.get("sigma")
    return f"{spec.controller} sigma={sigma:g}" if spec.controller == "rbf_dsc" and sigma != 0.01 else spec.controller


def link_mass_ratio(theta_hat: np.ndarray) -> np.ndarray:
    """The estimated links' total mass over the nominal one, per tick: the mass
    is the first of every body's 10 inertial parameters (control/adaptive.py)."""
    masses = theta_hat[:, 0::10].sum(axis=1)
    return masses / masses[0]


def measure(sweep_file: Path = SWEEP) -> list[dict]:
    """Every run of the sweep, with its figures and time series."""
    sweep = load_sweep(sweep_file)
    rows = []
    for spec in sweep.runs:
        result, _ = simulate_run(sweep.base, spec)
        if not result.meta.get("success", True):
            raise SystemExit(f"{label(spec)}: {result.meta.get('message')}")
        t = result.t
        e = np.linalg.norm(result.joint_error, axis=1)
        window = (t >= TRANSPORT[0] - 1e-12) & (t <= TRANSPORT[1] + 1e-12)
        row = {
            "label": label(spec),
            "disturbed": spec.disturbance_scale > 0,
            "t": t,
            "e": e,
            "median": float(np.median(e[window])),
            "p90": float(np.percentile(e[window], 90)),
            "tip": max_tip_error(result, after=TRANSPORT[0]),
            "tv": float(torque_total_variation(result).sum()),
            "signals": result.signals,
            "engine": result.meta.get("engine", "?"),
        }
        if spec.controller in ADAPTIVE and not row["disturbed"]:
            fixed, _ = simulate_run(sweep.base, replace(spec, gains={**spec.gains, "gamma": 0.0}))
            row["ratio"] = float(rms_joint_error(result, 1.0).max() / rms_joint_error(fixed, 1.0).max())
        rows.append(row)
    return rows


def figures(rows: list[dict]) -> dict:
    """The record's figures: per run (in the sweep's order) its label, case and
    figures [rad, m, N m]; the estimates at the end; the gamma = 0 ratio. Also
    by case and label (``none.rbf_dsc_sigma_0_1``), for the marked figures."""
    out = []
    for r in rows:
        s = r["signals"]
        fig = {k: r[k] for k in ("label", "disturbed", "median", "p90", "tip", "tv")}
        if "load_scale" in s:
            fig["p_hat"] = float(s["load_scale"][-1])
            fig["links_mass"] = float(link_mass_ratio(s["theta_hat"])[-1])
        if "weights" in s:
            fig["w_norm"] = float(np.linalg.norm(s["weights"][-1]))
        if "ratio" in r:
            fig["ratio"] = r["ratio"]
        out.append(fig)
    cases = {
        case: {re.sub(r"\W", "_", f["label"]): f for f in out if f["disturbed"] == d}
        for case, d in (("none", False), ("multisine", True))
    }
    return {"runs": out, **cases}


def estimates(f: dict, digits: tuple[int, int, int] = (4, 3, 2)) -> str:
    if "p_hat" in f:
        return f"p_hat {f['p_hat']:.{digits[0]}f}, links' mass {f['links_mass']:.{digits[1]}f}"
    if "w_norm" in f:
        return f"\\|W_hat\\| {f['w_norm']:.{digits[2]}f}"
    return ""


def table(figs: dict) -> str:
    """docs/adaptive_study.md's table: every run, undisturbed first."""
    lines = [
        "| controller | disturbance | median \\|e\\| [mrad] | p90 \\|e\\| [mrad] | max tip error [mm] "
        "| TV(u) [N m] | estimates at t = 4 s | RMS error / its gamma = 0 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    runs = figs["runs"]
    for r in sorted(runs, key=lambda r: (r["disturbed"], runs.index(r))):
        ratio = f"{r['ratio']:.3f}" if "ratio" in r else ""
        lines.append(
            f"| `{r['label']}` | {'multisine' if r['disturbed'] else 'none'} | {1e3 * r['median']:.3f} "
            f"| {1e3 * r['p90']:.3f} | {1e3 * r['tip']:.3f} | {r['tv']:.4g} | {estimates(r)} | {ratio} |"
        )
    return "\n".join(lines)


def readme_table(figs: dict) -> str:
    """README's table: the undisturbed runs with the default settings, fewer digits."""
    lines = [
        "| controller | median / p90 \\|e\\| [mrad] | max tip error [mm] | TV(u) [N m] | estimates at 4 s "
        "| RMS error after 1 s / with gamma = 0 |",
        "|---|---|---|---|---|---|",
    ]
    for r in figs["runs"]:
        if r["disturbed"] or " " in r["label"]:
            continue
        tv = f"{r['tv']:.2g} (chattering)" if r["label"] == "smc" else f"{r['tv']:.0f}"
        tv = tv.replace("e+0", "e")
        est = ""
        if "p_hat" in r:
            est = f"load mass {1.0 * r['p_hat']:.4f} (true 1.5), links' mass x{r['links_mass']:.2f} (true 1.3)"
        elif "w_norm" in r:
            est = f"\\|W_hat\\| {r['w_norm']:.1f}"
        median = f"{1e3 * r['median']:.3f}" if r["median"] < 1e-4 else f"{1e3 * r['median']:.2f}"
        ratio = f"{r['ratio']:.3f}" if r.get("ratio", 1) < 0.1 else f"{r['ratio']:.2f}" if "ratio" in r else ""
        lines.append(
            f"| `{r['label']}` | {median} / {1e3 * r['p90']:.2f} | {1e3 * r['tip']:.1f} | {tv} | {est} | {ratio} |"
        )
    return "\n".join(lines)


def render(record: dict) -> dict[str, str]:
    """The blocks of the published-figures convention (docs/published.py)."""
    figs = record["figures"]
    return {"table": table(figs), "readme": readme_table(figs)}


def figure(rows: list[dict], path: Path) -> None:
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), sharex=True)
    for r in rows:
        ax = axes[0, int(r["disturbed"])]
        ax.semilogy(r["t"], np.maximum(1e3 * r["e"], 1e-6), label=r["label"], lw=1)
    for k, title in enumerate(("no disturbance", "the paper's disturbance (multisine)")):
        axes[0, k].set(title=f"joint error norm |e|, {title}", ylabel="|e| [mrad]", ylim=(1e-3, None))
        axes[0, k].axvspan(*TRANSPORT, color="0.93", zorder=0)
        axes[0, k].legend(fontsize=8, ncol=2)
    ax = axes[1, 0]
    for r in rows:
        s = r["signals"]
        if "load_scale" in s:
            case = "multisine" if r["disturbed"] else "none"
            ax.plot(r["t"], s["load_scale"], label=f"load mass p_hat ({case})")
            ax.plot(r["t"], link_mass_ratio(s["theta_hat"]), "--", label=f"links' mass ({case})")
    ax.axhline(1.5, color="k", lw=0.5)
    ax.axhline(1.3, color="k", lw=0.5, ls="--")
    ax.set(title="adaptive (Slotine-Li): estimates over the nominal (true: 1.5 and 1.3)", xlabel="t [s]")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    for r in rows:
        if "weights" in r["signals"]:
            w = np.linalg.norm(r["signals"]["weights"], axis=(1, 2))
            ax.plot(r["t"], w, label=f"{r['label']} ({'multisine' if r['disturbed'] else 'none'})")
    ax.set(title="rbf_dsc: the network's weights", xlabel="t [s]", ylabel="|W_hat|_F")
    ax.legend(fontsize=8)
    fig.suptitle("links x1.3, load x1.5 in the plant; every controller keeps the nominal model")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=FIGURE, help="the figure (PNG)")
    args = parser.parse_args()
    t0 = time.perf_counter()
    rows = measure()
    engine = str(rows[0]["engine"]) if rows else "?"
    figure(rows, args.out)
    record = published.make_record(
        figures(rows),
        command="python docs/adaptive_study.py",
        engine=engine,
        script="adaptive_study",
        wall_s=round(time.perf_counter() - t0, 1),
    )
    changed = published.publish("adaptive_study", record, render(record))
    print(table(record["figures"]))
    print(
        f"\nwrote {args.out}, {published.record_path('adaptive_study').relative_to(ROOT)}",
        *(str(p.relative_to(ROOT)) for p in changed),
        sep=", ",
    )


if __name__ == "__main__":
    main()
