"""numpy-or-torch array helpers shared by the numerical layers (hydro, dynamics, metrics).

Functions written once for numpy arrays and torch tensors take their array library from their
inputs (:func:`array_namespace`); torch is imported only when a tensor is passed, so numpy callers
never pay for it.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import ModuleType
from typing import Any

import numpy as np

Array = Any
"""A numpy array or a torch tensor."""


def array_namespace(*arrays: Any) -> ModuleType:
    """``torch`` if any argument is a torch tensor, else ``numpy``.

    torch is imported only when a tensor is passed (so numpy callers never pay
    for it).
    """
    for a in arrays:
        if type(a).__module__.startswith("torch"):
            import torch

            return torch
    return np


def as_array(xp: ModuleType, value: Any, like: Any = None) -> Array:
    """Convert ``value`` to the namespace ``xp`` (float64/complex128 as appropriate)."""
    if xp is np:
        return np.asarray(value)
    if isinstance(value, xp.Tensor):
        return value
    arr = np.asarray(value)
    if not arr.flags.writeable:
        arr = arr.copy()  # torch does not wrap read-only buffers
    dtype = xp.complex128 if np.iscomplexobj(arr) else xp.float64
    return xp.as_tensor(arr, dtype=dtype)


def to_numpy(value: Any) -> np.ndarray:
    """A numpy array of ``value`` (torch tensors are detached: no gradient flows through)."""
    if type(value).__module__.startswith("torch"):
        return value.detach().cpu().numpy()
    return np.asarray(value)


class Workspace:
    """Reusable torch buffers for the large temporaries of a hot path, held for the last shape only.

    A hot path called again and again on arrays of the same shape (the GA's populations) would
    otherwise allocate and free megabytes per call: glibc maps such blocks afresh (and unmaps or trims
    them on free), so every call pays a minor page fault per 4 KiB touched. :meth:`begin` starts a
    call for a shape key (a different key drops every buffer, so memory is bounded by one shape's
    needs); :meth:`get` returns a named buffer of that call, grown to the largest size asked for under
    the key. A buffer is overwritten by the next call: results handed to callers must not be views of it.
    One call at a time uses the buffers (:meth:`claimed`); a concurrent call allocates its own.

    Attributes:
        nbytes: bytes held (the sum over the named buffers).
    """

    def __init__(self) -> None:
        self._key: Any = None
        self._buffers: dict[str, Any] = {}
        self._lock = threading.Lock()

    @contextmanager
    def claimed(self, wanted: bool = True) -> Iterator[Workspace | None]:
        """This workspace for one call, or None when not ``wanted`` or another thread holds it."""
        got = wanted and self._lock.acquire(blocking=False)
        try:
            yield self if got else None
        finally:
            if got:
                self._lock.release()

    def begin(self, key: Any) -> None:
        """Start a call for the shape ``key`` (hashable); a new key frees the buffers of the last one."""
        if key != self._key:
            self._key, self._buffers = key, {}

    def get(self, name: str, shape: tuple[int, ...], dtype: Any) -> Any:
        """A contiguous torch tensor ``shape`` of ``dtype`` (uninitialised) backed by the buffer ``name``."""
        import torch

        numel = math.prod(shape)
        buffer = self._buffers.get(name)
        if buffer is None or buffer.dtype != dtype or buffer.numel() < numel:
            buffer = self._buffers[name] = torch.empty(numel, dtype=dtype)
        return buffer[:numel].view(shape)

    @property
    def nbytes(self) -> int:
        return sum(b.numel() * b.element_size() for b in self._buffers.values())
