"""The Franka Panda tracking a task-space circle with DSC, SMC and CTC:
``examples/panda_circle.toml`` run headless, one line per controller
(needs the optional example-robot-data: pip install 'dsc_framework[robots]').

    python examples/panda_circle.py [--duration S] [--out DIR]
"""

from pathlib import Path

from headless import main

if __name__ == "__main__":
    raise SystemExit(main(Path(__file__).with_suffix(".toml"), description=__doc__))
