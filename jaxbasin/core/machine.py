"""What a measurement or a run was made on, recorded with every benchmark and report."""

from __future__ import annotations

import os
import platform
import time


def machine() -> dict:
    """Cores, processor, platform, Python, NumPy, JAX (version, backend, devices) and
    jaxbasin versions, and the local time. Starts JAX's backend (call it after choosing the
    device count)."""
    import jax
    import numpy as np

    import jaxbasin

    return {"cores": os.cpu_count(), "processor": platform.processor() or platform.machine(),
            "platform": platform.platform(), "python": platform.python_version(),
            "numpy": np.__version__, "jax": jax.__version__, "backend": jax.default_backend(),
            "jax_devices": jax.device_count(), "devices": [str(d) for d in jax.devices()],
            "jaxbasin": jaxbasin.__version__, "time": time.strftime("%Y-%m-%d %H:%M:%S")}
