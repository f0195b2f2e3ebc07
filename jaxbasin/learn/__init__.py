"""Learning: grids, initial-state samplers, batched Q-learning, the sequential oracle."""

from jaxbasin.learn.grid import Grid, graded_grid, thesis_walker_grid, uniform_grid
from jaxbasin.learn.qlearning import LearnResult, QConfig, Task, basin_size, learn, learn_step
from jaxbasin.learn.sampling import BoxSampler, ListSampler, SliceSampler

__all__ = [
    "BoxSampler", "Grid", "LearnResult", "ListSampler", "QConfig", "SliceSampler", "Task",
    "basin_size", "graded_grid", "learn", "learn_step", "thesis_walker_grid", "uniform_grid",
]
