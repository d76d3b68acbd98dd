"""Run the paper's scenario (DSC and SMC) and open the playback of both arms
carrying the load, the SMC robot a ghost in its own colour over the DSC one.

    python examples/paper_playback.py            # writes paper_playback.html, opens it in a browser
    python examples/paper_playback.py --no-open --out /tmp/paper.html --duration 2.5

The page is self-contained: it plays offline, straight from disk.
"""

from __future__ import annotations

import argparse
import sys
import webbrowser
from pathlib import Path

from dsc_framework import DSCError
from dsc_framework.config import ControllersSection, Scenario, SimulationSection, prepare, run
from dsc_framework.visualization import export_html


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("paper_playback.html"), help="HTML file to write")
    parser.add_argument("--duration", type=float, default=4.0, help="simulated time [s] (default: the paper's 4 s)")
    parser.add_argument("--no-open", action="store_true", help="only write the file (headless)")
    args = parser.parse_args(argv)
    try:
        prepared = prepare(
            Scenario(
                simulation=SimulationSection(duration=args.duration), controllers=ControllersSection(run=("dsc", "smc"))
            )
        )
        results = [run(prepared, name) for name in ("dsc", "smc")]
        path = export_html(results, args.out)
    except DSCError as err:
        print(f"paper_playback: {err}", file=sys.stderr)
        return 2
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
    if not args.no_open:
        webbrowser.open(path.resolve().as_uri(), new=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
