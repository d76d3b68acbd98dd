"""Reference motions, tabulated at the control ticks before a run.

* :mod:`.paper` — the paper's references (eq. 24-26);
* :mod:`.task` — task-space references of any robot's tool frames (and a load);
* :mod:`.paths` — their paths (segments, time profiles) and orientations;
* :mod:`.joint` — joint-space sinusoids and waypoints;
* :mod:`.ik` — inverse kinematics (analytic 2-link, damped least squares);
* :mod:`.tabulate` — joint references q, v, a at the ticks, and limit checks;
* :mod:`.settings` — reading their settings (errors carry the key path).
"""

from .ik import DampedLeastSquaresIK, TwoLinkIK, chain_reach
from .joint import JointSpaceReference, joint_space_reference
from .paper import PaperReference
from .paths import Orientation, PointPath, exp_profile, parse_orientation, parse_path, profile
from .tabulate import JointReference, joint_space_tabulate, limit_violations, tabulate_joint_reference
from .task import FrameTask, LoadTask, TaskReference, TaskSample, task_reference

#: Reference kinds of a scenario's ``[reference]``.
REFERENCE_KINDS = ("paper", "task", "joint")

__all__ = [
    "REFERENCE_KINDS",
    "DampedLeastSquaresIK",
    "FrameTask",
    "JointReference",
    "JointSpaceReference",
    "LoadTask",
    "Orientation",
    "PaperReference",
    "PointPath",
    "TaskReference",
    "TaskSample",
    "TwoLinkIK",
    "chain_reach",
    "exp_profile",
    "joint_space_reference",
    "joint_space_tabulate",
    "limit_violations",
    "parse_orientation",
    "parse_path",
    "profile",
    "tabulate_joint_reference",
    "task_reference",
]
