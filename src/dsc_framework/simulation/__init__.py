"""The sampled-data loop and its plant engines.

* :mod:`.loop` — :class:`Plant`, :class:`RunReference`, :func:`simulate`;
* :mod:`.native` — the compiled plant step.
"""

from .loop import PLANT_LOAD_MODES, Plant, RunReference, simulate, tick_times

__all__ = ["PLANT_LOAD_MODES", "Plant", "RunReference", "simulate", "tick_times"]
