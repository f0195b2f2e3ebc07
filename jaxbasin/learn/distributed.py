"""Learning across several processes or machines with ``jax.distributed`` (CPU: gloo).

Every process runs the same ``learn`` call; ``devices`` then counts the devices of all
processes (``jax.devices()`` is global after ``init_distributed``). Each process simulates
its share of the slots; the table writes are gathered across processes in slot order and
every process applies the same update to its replica, so the tables equal those of one
process with the same seed and batch (tested with two processes on 127.0.0.1).

On a cluster, start one process per machine (or per core) with the same command line:

    jaxbasin learn compass-walker --coordinator node0:12345 --num-processes 4 --process-id I

with I = 0 .. 3 (process 0 is the coordinator and writes the outputs). The coordinator port
must be reachable from every node; gloo then opens its own connections between them.
"""

from __future__ import annotations

import jax


def init_distributed(coordinator: str, num_processes: int, process_id: int) -> None:
    """Join a multi-process run (call before any JAX computation)."""
    if num_processes < 1:
        raise ValueError(f"num_processes must be >= 1, got {num_processes}")
    if not 0 <= process_id < num_processes:
        raise ValueError(f"process_id must be in 0..{num_processes - 1}, got {process_id}")
    if ":" not in coordinator:
        raise ValueError(f"coordinator must be HOST:PORT, got {coordinator!r}")
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address=coordinator, num_processes=num_processes,
                               process_id=process_id)
