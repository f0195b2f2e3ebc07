"""Shared test fixtures, and one XLA compilation cache for the whole run.

Many programs are compiled more than once in a run: by both pytest-xdist workers, and by
the command-line, notebook and multi-process tests, each a fresh Python process. JAX's
persistent compilation cache (set here, before ``jax`` is imported, and inherited by every
subprocess through the environment) lets the later ones load the compiled program instead
(measured: a four-link walker's Moreau loop 16.7 s -> 3.6 s on its second compile). The
cache keys include the program, the JAX version and the flags, so a cached executable is
the one a fresh compile would give. ``JAXBASIN_TEST_CACHE=0`` switches it off.
"""

import os
from pathlib import Path

if os.environ.get("JAXBASIN_TEST_CACHE", "1") != "0":
    _cache = Path(__file__).resolve().parent.parent / ".pytest_cache" / "jax-compilation"
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_cache))
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")

import jax  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture
def x64():
    """Run a test in float64 (references at 1e-10 need it); restores float32 afterwards."""
    with jax.enable_x64(True):
        yield
