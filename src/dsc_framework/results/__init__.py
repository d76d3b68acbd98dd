"""A run's data: :class:`SimulationResult` (:mod:`.result`), metrics
(:mod:`.metrics`) and matplotlib figures (:mod:`.figures`)."""

from .result import SimulationResult

__all__ = ["SimulationResult"]
