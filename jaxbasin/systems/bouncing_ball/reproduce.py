"""The bouncing ball's entry of ``jaxbasin reproduce``: its basin B of the goal G for
ε <, =, > 1 against the energy threshold E > c²/(2gε²) (thesis §6.2.1, Fig. 6.5).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxbasin.problems.reproduce import Outcome, Reproduction, at_least, save_png, within


def _bouncing_ball(quick: bool, out: Path) -> Outcome:
    """The simulated basins for ε <, =, > 1 against the energy threshold, and the share
    of G inside B (Fig. 6.5)."""
    from .exact import bouncing_ball_basins
    from .plots import plot_bouncing_ball

    data = bouncing_ball_basins()
    x, dx = np.meshgrid(data["x"], data["dx"], indexing="ij")
    g, c = 9.81, float(data["goal_speed"])
    energy = x + dx ** 2 / (2 * g)
    checks, numbers = [], {}
    from jaxbasin.basins.basin import compare_masks

    up = data["dx"] > c  # the raster row next to the floor, rising faster than c: G
    for eps, basin, e_star in zip(data["eps"], data["basin"], data["energy_threshold"],
                                  strict=True):
        analytic = energy > e_star
        cmp = compare_masks(basin, analytic)
        checks.append(at_least(f"ε = {eps:g}: IoU of simulated B vs E > c²/(2gε²)", cmp.iou,
                               0.98))
        inside = float(basin[0, up].mean())
        inside_exact = float(analytic[0, up].mean())
        checks.append(within(f"ε = {eps:g}: fraction of G (x' > c next to the floor) in B",
                             inside, inside_exact, 0.05))
        numbers[f"eps={eps:g}"] = {"iou": cmp.iou, "goal_in_basin": inside,
                                   "goal_in_basin_exact": inside_exact}
    fig = save_png(plot_bouncing_ball(data), out, "bouncing_ball.png")
    ious = ", ".join(f"{v['iou']:.3f}" for v in numbers.values())
    inside = ", ".join(f"{100 * v['goal_in_basin']:.0f} %" for v in numbers.values())
    return Outcome(
        f"IoU of simulated B vs the energy threshold {ious} (ε = "
        f"{', '.join(f'{e:g}' for e in data['eps'])}); share of G (c < x' < "
        f"{data['dx'][-1]:.3g}) inside B {inside}",
        numbers, checks, None, [fig],
        {"eps": data["eps"], "goal_speed": c, "raster": [len(data["x"]), len(data["dx"])],
         "gravity": g})


BOUNCING_BALL = Reproduction(
    "bouncing-ball", "Fig. 6.5",
    "bouncing ball: basin B of the goal G for ε <, =, > 1 (jaxbasin connect draws it too)",
    "§6.2.1",
    "\"If ε < 1 part of the goal region G lies outside the basin of attraction B\"; for ε = 1 "
    "and ε > 1 it does not.",
    "jaxbasin reproduce --only bouncing-ball", _bouncing_ball,
    systems=("bouncing-ball",))

#: The entries of ``jaxbasin reproduce`` (``Problem.reproductions``).
REPRODUCTIONS = (BOUNCING_BALL,)
