r"""Sweeps: many runs of one scenario, in parallel, recorded as they finish.

``dsc-sim sweep FILE.toml`` reads a sweep file, validates every setting
before any run, runs the runs through an executor and appends each finished
run's settings and metrics to a CSV results file; then it writes summary
tables and plots beside it. ``docs/sweeps.md`` is the user's guide; this
docstring is the reference.

Sweep file format
-----------------
Every section and key is optional; unknown ones are errors. Paths are
relative to the sweep file.

.. code-block:: toml

    [sweep]
    name = "my_sweep"        # default: the file's stem
    executor = "local"       # "local" (processes on this machine), "dask", or
                             #   "inline" (one run at a time in this process)
    workers = 0              # processes / LocalCluster workers; 0 = every core
    scheduler = "tcp://host:8786"   # dask only: an existing scheduler (default: a LocalCluster)
    samples = 50             # random draws (0, default: none, the grid only)
    seed = 1                 # master seed of the random draws (default 0)
    results = "results.csv"  # results file name inside the output folder (not a summary file's)

    [base]                   # the scenario every run starts from
    scenario = "paper"       # "paper" (the built-in one, default) or a scenario TOML file
    urdf = "robot.urdf"      # overrides of the base scenario: urdf, path, initial,
    duration = 4.0           #   duration [s], control_rate [Hz], substeps,
                             #   plant_load, transient [s], safety

    [grid]                   # axes of a cartesian product: each a list of values
    controller = ["dsc", "smc"]      # default: the base scenario's controllers
    disturbance_kind = ["multisine"] # default: the base scenario's kind
    disturbance_scale = [0.0, 1.0]   # >= 0, multiplies the base disturbance's amplitude
    load_mass_factor = [1.0, 1.2]    # factors (> 0) on the plant's load mass ...
    load_mu_factor = [1.0]           # ... and friction coefficient
    link_mass_factor = [1.0, 1.2]    # factors on every link's mass, com, inertia and
    link_com_factor = [1.0]          #   every joint's damping in the plant (on top of
    link_inertia_factor = [1.0]      #   [perturb])
    joint_damping_factor = [1.0]
    seed = [0, 1, 2]                 # replicate seeds (integers >= 0)
    [grid.gains.dsc]                 # gain values per controller (each > 0)
    c1 = [25.0, 50.0, 100.0]

    [random]                 # uniform draws in [lo, hi], one set per sample
    disturbance_scale = [0.0, 2.0]   # the numeric axes of [grid], each as [lo, hi]
    load_mass_factor = [0.8, 1.2]
    [random.gains.smc]
    k = [10.0, 40.0]

    [perturb]                # the plant's model mismatch, in every run (a scenario's [plant] keys)
    link_mass_factor = { "*" = 1.0, arm1_link2 = 1.1 }   # link -> factor ("*": every link)
    link_com_factor = {}     # link -> factor on the centre-of-mass position
    link_inertia_factor = {} # link -> factor on the inertia tensor
    joint_damping_factor = {}  # joint -> factor on the viscous friction
    load_mass_factor = 1.0   # on the load's mass and friction (times the axes)
    load_mu_factor = 1.0
    inertia_follows_mass = true
    [perturb.random]         # per-link (per-joint) factors uniform in [1 - x, 1 + x],
    mass = 0.2               #   drawn from the run's seed
    damping = 0.0

Runs
----
The runs are the grid's cartesian product (controllers carry their own gain
grids), times ``samples`` random draws when ``samples > 0``. Each draw sets
every ``[random]`` axis for every grid point, so all controllers meet the
same draws (common random numbers: a paired comparison; our choice). The
order is draw by draw, the grid inside. A run's **seed** is the grid's
``seed`` (default: ``sweep.seed``) without draws; with draws it is derived
from ``(sweep.seed, draw, grid seed)``. It seeds ``[perturb.random]`` and a
``"noise"`` disturbance (our choice). The plant's model is the product of
``[perturb]``, the run's ``[perturb.random]`` draw and the ``link_*_factor`` /
``joint_damping_factor`` axes (:func:`dsc_framework.physics.perturb.combine`); the
controller always keeps the nominal model and load.

``disturbance_scale`` multiplies the kind's amplitude option (our choice):
the first of ``scale``, ``rms``, ``amplitude`` its class takes (``multisine``
scale, ``noise`` rms, ``step`` / ``pulse`` amplitude); ``none`` ignores it.
Options of the base scenario's disturbance carry over when the kind is the
base's.

A run's **id** is a stable hash (SHA-256, 16 hex digits) of its settings: the
base scenario (and its URDF's text), controller, gains, disturbance, load
factors, seed and the plant's perturbation factors.

Results file
------------
One CSV line per finished run (columns :data:`COLUMNS`), written and
flushed and fsynced by the parent process alone, one line at a time, as the
run finishes. A sweep locks its output folder for its session
(:func:`dsc_framework.fileio.folder_lock`): a second sweep on it fails at
once, naming the first's process id. ``--resume`` skips the run ids already
recorded (failed ones too: a run is deterministic); without it a results file
that holds runs is an error. At start a trailing partial line (a crash in the
middle of a write: no newline, or NUL bytes) is dropped by rewriting the file
atomically without it; any other line that is not a run's row is an error
naming it, and so is a recorded row that is not this sweep's (an unknown run
id: the sweep file changed; a settings column that differs from the run's; a
metric that is not a number). The results file is created only once the
executor has started. A run that diverges or raises a :class:`DSCError` is
recorded with status ``failed`` and its message; an unexpected exception in a
run as ``error``; the sweep goes on. Ctrl-C stops submitting, records the runs
still running when they finish (a second Ctrl-C abandons them; later ones are
ignored while the session winds up) and reports how to resume.

Summaries (:func:`write_summary`): ``summary.csv`` and ``summary.md`` (per
controller and varied gains, and per disturbance scale when it is a grid axis
of at most 12 values),
``tip_error_vs_disturbance.png``, ``torque_tv_vs_disturbance.png`` and
``friction_use.png`` in the output folder.
"""

from __future__ import annotations

from .core import run_sweep
from .errors import SweepError
from .executors import EXECUTORS
from .executors import make_executor as make_executor
from .progress import SweepProgress
from .report import SweepReport
from .results import COLUMNS, read_results
from .runner import execute_run, simulate_run
from .runs import RunSpec, Sweep
from .spec import load_sweep
from .summary import SUMMARY_FILES, format_table, summarize, write_summary

__all__ = [
    "COLUMNS",
    "EXECUTORS",
    "RunSpec",
    "Sweep",
    "SweepError",
    "SweepProgress",
    "SUMMARY_FILES",
    "SweepReport",
    "execute_run",
    "format_table",
    "load_sweep",
    "read_results",
    "run_sweep",
    "simulate_run",
    "summarize",
    "write_summary",
]
