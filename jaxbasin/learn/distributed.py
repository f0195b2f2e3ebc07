"""Splitting a run across devices, processes and machines (``jax.sharding``, ``jax.distributed``).

One process: ``batch_sharding(D)`` splits the slots over D local devices (``learn(...,
devices=D)``). Several processes (CPU: gloo):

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
import numpy as np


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


def batch_sharding(devices: int):
    """Sharding of the episode (slot) axis over the first ``devices`` devices (None for 1).

    On a CPU, ``XLA_FLAGS=--xla_force_host_platform_device_count=2`` (set before JAX starts)
    gives two devices, one per core; after ``init_distributed`` the devices of every
    process count."""
    if devices == 1:
        return None
    available = jax.devices()
    if devices < 1 or devices > len(available):
        raise ValueError(
            f"devices must be in 1..{len(available)} (the devices JAX sees), got {devices}; "
            "on a CPU set XLA_FLAGS=--xla_force_host_platform_device_count=N before JAX starts")
    mesh = jax.sharding.Mesh(np.asarray(available[:devices]), ("batch",))
    return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("batch"))


def replicated(sharding):
    """The fully replicated sharding on ``sharding``'s mesh."""
    return jax.sharding.NamedSharding(sharding.mesh, jax.sharding.PartitionSpec())


def pin_batch(tree, sharding):
    """Pin a pytree's layout: arrays with a leading batch axis split along it, scalars
    replicated (inside jit; the identity for ``sharding`` None)."""
    if sharding is None:
        return tree
    rep = replicated(sharding)
    return jax.tree.map(
        lambda x: jax.lax.with_sharding_constraint(x, sharding if x.ndim else rep), tree)


def to_global(x, sharding):
    """A host value as an array with ``sharding``, also when the sharding spans devices of
    several processes (``jax.distributed``): each process supplies its own shards."""
    x = np.asarray(x)
    return jax.make_array_from_callback(x.shape, sharding, lambda index: x[index])


def to_host(x) -> np.ndarray:
    """An array's value on the host of this process (gathered across processes if needed)."""
    if getattr(x, "is_fully_addressable", True):
        return np.asarray(x)
    if x.sharding.is_fully_replicated:
        return np.asarray(x.addressable_data(0))
    from jax.experimental import multihost_utils

    return np.asarray(multihost_utils.process_allgather(x, tiled=True))
