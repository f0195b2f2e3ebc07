"""What a learning run resumes from: ``LearnState``, and its flat arrays for ``checkpoint.npz``.

A run is fully described by its seed, task and configuration (``jaxbasin.learn.qlearning``)
plus this state after some chunk: the tables, the slots in flight (the task's states
included) and the learning curve so far. Continuing from it gives the uninterrupted run.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import numpy as np

from jaxbasin.learn.rng import run_keys
from jaxbasin.learn.slots import Slots, init_slots

_SLOT_FIELDS = ("episode", "t", "ret", "next_episode", "finished")


@dataclass(frozen=True)
class LearnState:
    """A resumable learner state (host arrays).

    q: tables (T, S, A) float32; slots: the ``Slots`` in flight; counts, sums: per learning
    step so far, episodes ended and the sum of their returns (the curve); episodes: the
    run's total."""

    q: np.ndarray
    slots: Slots
    counts: np.ndarray
    sums: np.ndarray
    episodes: int

    def to_arrays(self) -> dict:
        """Flat named arrays (for ``np.savez``): ``q``, ``counts``, ``sums``, ``episodes``,
        ``slot_<field>`` and ``state_<path>`` per leaf of the task's state."""
        out = {"q": self.q, "counts": self.counts, "sums": self.sums,
               "episodes": np.asarray(self.episodes)}
        out.update({f"slot_{k}": np.asarray(getattr(self.slots, k)) for k in _SLOT_FIELDS})
        for path, leaf in jax.tree_util.tree_flatten_with_path(self.slots.state)[0]:
            out[_state_name(path)] = np.asarray(leaf)
        return out

    @classmethod
    def from_arrays(cls, arrays, task) -> LearnState:
        """Inverse of ``to_arrays``; ``task`` gives the structure of its state (a
        ``KeyError`` names a missing array)."""
        template = jax.eval_shape(jax.vmap(task.start), np.zeros((1, task.n_uniforms),
                                                                  np.float32))
        paths, treedef = jax.tree_util.tree_flatten_with_path(template)
        leaves = [np.asarray(arrays[_state_name(p)]) for p, _ in paths]
        state = jax.tree_util.tree_unflatten(treedef, leaves)
        slots = Slots(state=state, **{k: np.asarray(arrays[f"slot_{k}"])
                                      for k in _SLOT_FIELDS})
        return cls(np.asarray(arrays["q"]), slots, np.asarray(arrays["counts"]),
                   np.asarray(arrays["sums"]), int(arrays["episodes"]))

    def extended(self, task, cfg, seed: int, episodes: int) -> LearnState:
        """This state (of a run of N episodes) made the state of a run of ``episodes`` >= N
        episodes, to pass to ``learn(..., episodes, state=...)``.

        If no slot has gone idle yet (an interrupted run whose every slot still holds an
        episode), the total only decides future restarts, so the continued run is exactly
        the uninterrupted run of ``episodes`` episodes. A finished run (all N episodes
        done) is continued by a second phase: the slots start episodes N, N+1, ... afresh
        (each episode's random numbers are those of its id under ``seed``, as always) from
        the finished run's tables and curve. That is exactly the uninterrupted longer run at
        ``batch = 1``; with more slots it differs from it, because the last rounds of the
        first phase ran with draining slots (the longer run would have refilled them), but
        it is deterministic and resumable like any run. A run interrupted while its last
        episodes were finishing (some slots idle, not all done) cannot be extended: finish
        it first."""
        old = self.episodes
        if episodes == old:
            return self
        if episodes < old:
            raise ValueError(f"episodes ({episodes:,}) must be at least the {old:,} of the run "
                             "to continue (a run cannot be shortened)")
        if np.all(np.asarray(self.slots.episode) >= 0):
            return dataclasses.replace(self, episodes=episodes)
        finished = int(np.asarray(self.slots.finished))
        if finished < old:
            raise ValueError(f"the run was interrupted while its last episodes finished "
                             f"({finished:,} of {old:,} done): continue it to {old:,} episodes "
                             "first, then extend it")
        _, seed32 = run_keys(seed)
        fresh = init_slots(task, cfg, seed32, old, episodes)
        return dataclasses.replace(self, slots=jax.tree.map(np.asarray, fresh), episodes=episodes)


def _state_name(path) -> str:
    """``state_x`` for a state leaf at path ``.x`` (``state_0_1`` for tuple items)."""
    parts = []
    for k in path:
        for attr in ("name", "key", "idx"):
            if hasattr(k, attr):
                parts.append(str(getattr(k, attr)))
                break
    return "state_" + "_".join(parts) if parts else "state"
