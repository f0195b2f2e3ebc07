"""The systems, one package each (docs/systems.md, docs/architecture.md).

A system package holds ``dynamics.py`` (a frozen parameter pytree with pure dynamics) and
``problem.py`` (the ``Problem`` that tells the tools how to learn, sweep, benchmark,
simulate and reproduce it), and where the system has them ``reference.py`` (its ground
truth), ``numpy_twin.py`` (a hand-vectorized baseline), ``plots.py``, ``exact.py``.
``jaxbasin.problems.registry`` discovers every ``systems/*/problem.py``; this package
imports none of them by itself.
"""
