"""Write a saved run's meshcat playback as one self-contained HTML file.

    python examples/playback.py                       # results/dsc.npz -> results/dsc.html
    python examples/playback.py results/smc.npz --out /tmp/smc.html --fps 60
    python examples/playback.py results/dsc.npz --open    # also open it in a browser

The page works offline, straight from disk: it plays the motion at its true
time scale; append ``#t=1.5`` to its address to open it paused at 1.5 s.
Without ``--open`` nothing but the file is written, so it runs headless.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from dsc_framework.errors import DSCError
from dsc_framework.visualization import DEFAULT_FPS, export_html


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", nargs="?", default="results/dsc.npz", help="saved run (.npz); default %(default)s")
    parser.add_argument("--out", help="HTML file to write (default: the run file with .html)")
    parser.add_argument("--fps", type=float, default=DEFAULT_FPS, help="frames per second of motion time")
    parser.add_argument("--open", action="store_true", help="open the page in the default web browser")
    args = parser.parse_args(argv)

    out = Path(args.out) if args.out else Path(args.run).with_suffix(".html")
    start = time.perf_counter()
    try:
        path = export_html(args.run, out, fps=args.fps)
    except DSCError as err:
        print(f"playback: {err}", file=sys.stderr)
        return 2
    size_mb = path.stat().st_size / 1e6
    print(f"wrote {path} ({size_mb:.2f} MB in {time.perf_counter() - start:.2f} s)")
    if args.open:
        import webbrowser

        webbrowser.open(path.resolve().as_uri(), new=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
