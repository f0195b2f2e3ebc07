import jax
import pytest


@pytest.fixture
def x64():
    """Run a test in float64 (references at 1e-10 need it); restores float32 afterwards."""
    with jax.enable_x64(True):
        yield
