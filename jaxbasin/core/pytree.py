"""Frozen dataclasses that are JAX pytrees.

A system's parameters are a frozen dataclass whose numeric fields are pytree leaves (so a
parameter set can be traced, swept and vmapped) and whose structural fields (counts, flags,
names) are static metadata.  Mark a static field with ``static_field()``.

Unlike ``jax.tree_util.register_dataclass``, unflattening bypasses ``__init__``: validation in
``__post_init__`` runs once, on the concrete values a user passes, and never on tracers.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

import jax

T = TypeVar("T")


def static_field(default: Any = dataclasses.MISSING, **kwargs: Any) -> Any:
    """A dataclass field that is pytree metadata (hashable, part of the jit cache key)."""
    metadata = {**kwargs.pop("metadata", {}), "static": True}
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=metadata, **kwargs)
    return dataclasses.field(default=default, metadata=metadata, **kwargs)


def pytree_dataclass(cls: type[T]) -> type[T]:
    """Decorator: frozen dataclass registered as a pytree (static fields via ``static_field``)."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cls)
    data_names = tuple(f.name for f in fields if not f.metadata.get("static", False))
    meta_names = tuple(f.name for f in fields if f.metadata.get("static", False))

    def flatten_with_keys(obj):
        children = tuple((jax.tree_util.GetAttrKey(n), getattr(obj, n)) for n in data_names)
        return children, tuple(getattr(obj, n) for n in meta_names)

    def flatten(obj):
        data = tuple(getattr(obj, n) for n in data_names)
        return data, tuple(getattr(obj, n) for n in meta_names)

    def unflatten(meta, data):
        obj = object.__new__(cls)
        for name, value in zip(data_names, data, strict=True):
            object.__setattr__(obj, name, value)
        for name, value in zip(meta_names, meta, strict=True):
            object.__setattr__(obj, name, value)
        return obj

    jax.tree_util.register_pytree_with_keys(cls, flatten_with_keys, unflatten, flatten)
    return cls
