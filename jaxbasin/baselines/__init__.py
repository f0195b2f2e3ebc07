"""Baselines for the batched JAX learners: the same problems, solved the ways one would without
JAX (``jaxbasin bench`` measures them in the same run as the engines).

- ``problem``: the Q problem (``Problem``) read from a ``jaxbasin.problems.setup.Setup``
  (walker or cubic), shared by the two Q baselines: parameters, grid, start distribution,
  learning constants.
- ``numpy_q``: ``numpy_vectorized``, the hand-vectorized NumPy Q learner over the batch
  (float32 RK4 on component arrays, finished episodes dropped, ``np.add.at`` updates).
- ``scipy_episodes``: ``scipy_per_episode``, one episode at a time with ``solve_ivp`` per
  decision, as the thesis did; needs scipy, an optional dependency imported only when the
  baseline runs.
- ``numpy_m``: ``numpy_mtable``, the NumPy M-table learner of a multi-surface-ball subtask
  (packed uint32 bitsets OR-ed in with ``np.bitwise_or.at``).

Import the module you need (``from jaxbasin.baselines import numpy_q``); this package imports
none of them by itself.
"""
