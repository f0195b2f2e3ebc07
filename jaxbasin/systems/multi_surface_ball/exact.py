"""The multi-surface ball's exact answers, from energy alone (no table, no integrator):
the switch intervals of every subtask of a sequence (the oracle of ``connect``), the
single ball's basins of Fig. 6.5 and the energy curves that bound them."""

from __future__ import annotations

import numpy as np

from jaxbasin.systems.bouncing_ball.exact import energy_curve

from .flight import height_ratio


def analytic_switch_intervals(restitutions, levels, pairs, cyclic: bool, law: str,
                              h_max: float, max_passes: int = 10_000) -> dict:
    """Exact sets of switch heights for ``horizon = 1`` (0-based pairs), as intervals [lo, hi).

    Subtask n from surface a to b: a start apex h in (0, h_max) on a flies to r_a h
    (r = ε² or ε), where the switch needs r_a h >= L(|b - a|) (L(0) = 0, L(1) = L1,
    L(2) = L2) and r_a h < h_max (window): G_n = [L_n, min(1, r_a) h_max). Handing over at
    height h' on b, the next subtask switches at r_b h', so
    G^red_n = G_n ∩ G^red_{n+1} / r_b: lo_n = max(lo_n, lo_{n+1} / r_b),
    hi_n = min(hi_n, hi_{n+1} / r_b); backward once (acyclic) or round the cycle to a fixed
    point. Returns {"goal": [(lo, hi)], "reduced": [(lo, hi) or None], "possible": bool,
    "ratios": [r_a]}."""
    lv = (0.0, float(levels[0]), float(levels[1]))
    r = [height_ratio(float(e), law) for e in restitutions]
    goal = [(lv[abs(b - a)], min(1.0, r[a]) * h_max) for a, b in pairs]
    n = len(pairs)
    impossible = {"goal": goal, "reduced": [None] * n, "possible": False, "ratios": r}
    if any(not lo < hi for lo, hi in goal):
        return impossible
    red = list(goal)
    for _ in range(max_passes if cyclic else 1):
        before = list(red)
        for k in range(n - 1 if cyclic else n - 2, -1, -1):
            nxt, rb = red[(k + 1) % n], r[pairs[k][1]]
            lo, hi = max(red[k][0], nxt[0] / rb), min(red[k][1], nxt[1] / rb)
            if not lo < hi:
                return impossible
            red[k] = (lo, hi)
        if red == before:
            break
    return {"goal": goal, "reduced": red, "possible": True, "ratios": r}


def switch_boundary(interval, ratio: float, xs, dxs, gravity: float) -> list:
    """The edges of a switch-height interval [lo, hi) over (x, x') of the start surface:
    the next apex is E = x + x'^2 / 2g rising (x' > 0) and ratio · E after the bounce
    (x' <= 0); a list of (x, x') curves inside the raster (empty for no interval)."""
    if interval is None:
        return []
    v = np.linspace(dxs[0], dxs[-1], 400)
    curves = []
    for level in interval:
        for sel, scale in ((v > 0, 1.0), (v <= 0, ratio)):
            curves.append(energy_curve(level / scale, v[sel], gravity, xs[0], xs[-1]))
    return curves


