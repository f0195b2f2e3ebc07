"""What a finished learning run leaves in its folder: tables, the basin on the slice, the
figures, the problem's extra analyses, and ``summary.json`` with the settings that made it.

    q.npz            q (T, S, A) float32, curve: mean return per batch of episodes
    basin.npz        the slice axes, mask (max_a Q > eps), verified, value (max_a Q),
                     reference (all in the axes' shape)
    *.png            basin.png (or the problem's own figures), learning_curve.png, extras
    summary.json     written by the caller (the CLI adds timings)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxbasin.plots import save_experiment_figures


def write_outputs(experiment, problem, out, extras: bool = True) -> dict:
    """Write the run's arrays and figures into ``out`` and run the problem's extra analyses
    (unless ``extras`` is False); returns the summary (``Experiment.summary`` plus the
    extras' entries and ``figures``, the paths written)."""
    out = Path(out)
    setup, result = experiment.setup, experiment.result
    summary = experiment.summary()
    np.savez_compressed(out / "q.npz", q=result.q, curve=result.curve)
    np.savez_compressed(out / "basin.npz", **setup.axes, mask=experiment.mask,
                        verified=experiment.verified, value=experiment.value,
                        reference=setup.reference)
    figures = save_experiment_figures(experiment, out, problem.figures)
    if extras and problem.extras is not None:
        more, paths = problem.extras(experiment, out)
        summary.update(more)
        figures += list(paths)
    summary["figures"] = figures
    return summary
