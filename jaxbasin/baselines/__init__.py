"""Baselines for the batched JAX learners: the same problems, solved the ways one would without
JAX (``jaxbasin bench`` measures them in the same run as the engines).

The loops here are generic; a system brings its dynamics as a twin, written in its package
(``jaxbasin/systems/<name>/numpy_twin.py``, ``scipy_twin.py``), and its ``BenchPlan``'s
``numpy`` / ``scipy`` callables pass the twin in.

- ``problem``: the Q problem (``TwinProblem``) read from a ``jaxbasin.problems.setup.Setup``,
  shared by the two Q baselines: controls, decision interval and substeps, grid, start box,
  learning constants.
- ``numpy_q``: ``numpy_vectorized``, the hand-vectorized NumPy Q learner over the batch
  (float32 RK4 on component arrays, finished episodes dropped, ``np.add.at`` updates), with
  the system's ``NumpyTwin`` (vector field, terminal sets, events).
- ``numba_q``: ``numba_learn``, the engine's own algorithm (slots, counter hashes, the same
  decision and update) compiled by numba, parallel over tiles of slots, with the system's
  ``NumbaTwin`` kernels; numba (the ``speed`` extra) is imported only when a twin is built.
- ``scipy_episodes``: ``scipy_per_episode``, one episode at a time with the system's
  ``ScipyTwin`` (one ``solve_ivp`` per decision), as the thesis did; needs scipy, an
  optional dependency imported only when the baseline runs.

Import the module you need (``from jaxbasin.baselines import numpy_q``); this package imports
none of them by itself.
"""
