"""Generic figures from experiment data (nothing is computed here: plots take what
experiments return); a system's own figures live in its package (``systems/<name>/plots.py``)."""

from jaxbasin.plots.figures import (
    plot_basin,
    plot_bench,
    plot_learning_curve,
    plot_sweep,
    save_experiment_figures,
    save_figure,
)

__all__ = ["plot_basin", "plot_bench", "plot_learning_curve", "plot_sweep",
           "save_experiment_figures", "save_figure"]
