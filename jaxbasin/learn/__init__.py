"""Learning: start samplers, the Q engine (``qlearning``) and its parts (``config``,
``rng``, ``slots``, ``updates``, ``distributed``, ``resume``), the M engine (``mtable``), the
sequential oracle. Engines see problems through ``jaxbasin.tasks``; grids are
``jaxbasin.core.grid``."""

from jaxbasin.learn.config import QConfig
from jaxbasin.learn.qlearning import LearnResult, basin_size, learn, learn_step
from jaxbasin.learn.resume import LearnState
from jaxbasin.learn.sampling import BoxSampler, ListSampler, SliceSampler

__all__ = [
    "BoxSampler", "LearnResult", "LearnState", "ListSampler", "QConfig", "SliceSampler",
    "basin_size", "learn", "learn_step",
]
