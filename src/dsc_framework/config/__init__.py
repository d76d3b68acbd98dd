"""Scenario files (TOML): their sections, reading, building and running one scenario.

* :mod:`.sections` — :class:`Scenario` and its sections (one per TOML table);
* :mod:`.contact` — its ``[contact]`` section, the contact plant's settings;
* :mod:`.loader` — :func:`load_scenario` (TOML file -> Scenario);
* :mod:`.build` — the robot, controllers and disturbance (:func:`build_robot`);
* :mod:`.budget` — a run's memory and time, checked before it starts;
* :mod:`.prepare` — :func:`prepare` (models, grasp, tabulated references);
* :mod:`.run` — :func:`run` (one controller).
"""

from .budget import LongRunWarning
from .build import RobotBuild, build_robot
from .contact import ContactSection, UnusedContactWarning
from .loader import load_scenario
from .prepare import Prepared, ReferenceLimitWarning, prepare
from .run import run
from .sections import (
    INITIAL_MODES,
    ControllersSection,
    DisturbanceSection,
    LoadSection,
    MetricsSection,
    PlantSection,
    ReferenceSection,
    RobotSection,
    Scenario,
    SimulationSection,
)

__all__ = [
    "INITIAL_MODES",
    "ContactSection",
    "ControllersSection",
    "DisturbanceSection",
    "LoadSection",
    "LongRunWarning",
    "MetricsSection",
    "PlantSection",
    "Prepared",
    "ReferenceLimitWarning",
    "ReferenceSection",
    "RobotBuild",
    "RobotSection",
    "Scenario",
    "SimulationSection",
    "UnusedContactWarning",
    "build_robot",
    "load_scenario",
    "prepare",
    "run",
]
