"""The sampled-data loop and its plant engines.

* :mod:`.loop` — :class:`RunReference`, :func:`simulate` (one loop for both engines);
* :mod:`.stepper` — the :class:`PlantStepper` interface between the loop and an engine;
* :mod:`.python_plant` — :class:`Plant` and the Python engine's stepper;
* :mod:`.native` — the compiled plant step and its stepper.
"""

from .loop import PLANT_LOAD_MODES, Plant, RunReference, simulate, tick_times
from .stepper import PlantStepper

__all__ = ["PLANT_LOAD_MODES", "Plant", "PlantStepper", "RunReference", "simulate", "tick_times"]
