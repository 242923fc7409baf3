"""numpy-or-torch array helpers shared by the numerical layers (hydro, dynamics, metrics).

Functions written once for numpy arrays and torch tensors take their array library from their
inputs (:func:`array_namespace`); torch is imported only when a tensor is passed, so numpy callers
never pay for it.
"""

from __future__ import annotations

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
