"""The Q-table update of one batched step and its duplicate rule (docs/learning.md).

All slots read the table as it was at the start of the step, then all their updates are
applied at once. **Duplicate rule**: when several slots update the same (s, a) in the same
step, the entry moves by α times the *mean* of their TD errors, summed in slot order. With
``batch = 1`` this is exactly sequential Q-learning (eq. 4.2).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp

from jaxbasin.core.pytree import pytree_dataclass

if TYPE_CHECKING:
    from jaxbasin.learn.config import QConfig

# Table indices come from ``task.cell`` (clipped to the grid) and action indices below
# the action count, so gathers and scatters skip XLA's bounds handling.
IN_BOUNDS = "promise_in_bounds"


def apply_updates(q, flat, delta, active, alpha, rule: str = "scatter"):
    """Move q (T, S, A) at flat indices s*A + a (B,) by α × the mean TD error (T, B) of the
    active slots writing each entry (the duplicate rule of the module docstring).

    ``rule`` says how the colliding errors are summed (the mean is the same up to rounding):
    "scatter" (default) scatter-adds errors and counts; XLA's CPU scatter applies the writes
    one after another in slot order, so the sums are the same on every run and, because
    every device applies the same gathered writes, on any device split (tested). On
    accelerators, where scatter-adds race, use "sorted", whose order is fixed by
    construction; on this CPU it was 2.4× slower overall (``benchmarks/probes/update_rule.py``).
    """
    if rule == "scatter":
        return apply_updates_scatter(q, flat, delta, active, alpha, empty_tally(q, flat))[0]
    return apply_updates_sorted(q, flat, delta, active, alpha)


@pytree_dataclass
class Tally:
    """The scatter rule's count array ``counts`` (S·A,), holding the counts of the writes
    ``flat`` (W,) with weights ``w`` (W,) of the previous step (zeros elsewhere). Kept across
    the steps of a compiled loop, it is cleared by subtracting those writes in the same
    scatter that adds the new ones (exact small integers) instead of filling a table-sized
    array every step (measured 1.4 ms of a ~18 ms compass-walker step)."""

    counts: jax.Array
    flat: jax.Array
    w: jax.Array


def empty_tally(q, flat) -> Tally:
    return Tally(jnp.zeros((q.shape[1] * q.shape[2],), q.dtype), jnp.zeros_like(flat),
                 jnp.zeros(flat.shape, q.dtype))


def apply_updates_scatter(q, flat, delta, active, alpha, tally: Tally):
    """The "scatter" rule; returns (q, the tally of this step's writes)."""
    n_tables = q.shape[0]
    w = active.astype(q.dtype)
    counts = tally.counts.at[jnp.concatenate([tally.flat, flat])].add(
        jnp.concatenate([-tally.w, w]), mode=IN_BOUNDS)
    c = counts.at[flat].get(mode=IN_BOUNDS)  # exact integers
    upd = alpha * delta * w / jnp.where(c > 0, c, 1.0)
    idx = flat
    if flat.shape[0] == 1:
        # One write would become a dynamic-update-slice that XLA fuses with the table reads,
        # copying the whole table every step (1.5 ms at batch 1 on the thesis table); a
        # second write of +0.0 to entry 0 keeps it an in-place scatter and changes nothing.
        idx = jnp.concatenate([flat, jnp.zeros((1,), flat.dtype)])
        upd = jnp.concatenate([upd, jnp.zeros((n_tables, 1), upd.dtype)], axis=1)
    q = q.reshape(n_tables, -1).at[:, idx].add(upd, mode=IN_BOUNDS).reshape(q.shape)
    return q, Tally(counts, flat, w)


def apply_updates_sorted(q, flat, delta, active, alpha):
    """The "sorted" rule. The sums are formed in a fixed order that does not depend on how
    the batch is laid out:
    the writes are sorted by (entry, episode position) with a stable sort, summed per entry
    by a segmented ``associative_scan``, and each entry is written once. Scatter-adds of
    colliding floats would instead sum in an order the compiler and the device split choose,
    so a two-device run could differ from a one-device run in the last bit (and then in an
    argmax). This also avoids a table-sized count array per decision.
    """
    n_tables, n_cells, n_actions = q.shape
    n = n_cells * n_actions
    key = jnp.where(active, flat, n)  # inactive writes sort last and are dropped
    order = jnp.argsort(key, stable=True)
    k = key[order]
    values = jnp.concatenate([delta[:, order], jnp.ones((1, k.shape[0]), delta.dtype)])
    new_run = jnp.concatenate([jnp.ones((1,), bool), k[1:] != k[:-1]])
    last_of_run = jnp.concatenate([k[1:] != k[:-1], jnp.ones((1,), bool)])

    def segmented_sum(a, b):  # (start flag, partial sum); b follows a
        fa, va = a
        fb, vb = b
        return fa | fb, jnp.where(fb, vb, va + vb)

    _, sums = jax.lax.associative_scan(segmented_sum, (new_run[None, :], values), axis=1)
    mean = sums[:-1] / sums[-1:]
    target = jnp.where(last_of_run & (k < n), k, n)  # one write per entry; n is dropped
    qf = q.reshape(n_tables, n).at[:, target].add(alpha * mean, mode="drop")
    return qf.reshape(q.shape)


def rewards_for(cfg: QConfig, status):
    """Reward per table (T, B) for end statuses ``status`` (B,)."""
    return jnp.stack([
        jnp.where(jnp.isin(status, jnp.asarray(scheme)), cfg.reward, 0.0).astype(jnp.float32)
        for scheme in cfg.reward_schemes
    ])
