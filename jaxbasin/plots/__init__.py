"""Figures from experiment data (nothing is computed here: plots take what experiments
return)."""

from jaxbasin.plots.figures import (
    plot_basin,
    plot_gridworld,
    plot_learning_curve,
    plot_pd_basins,
    plot_sweep,
    save_experiment_figures,
    save_figure,
)

__all__ = ["plot_basin", "plot_gridworld", "plot_learning_curve", "plot_pd_basins", "plot_sweep",
           "save_experiment_figures",
           "save_figure"]
