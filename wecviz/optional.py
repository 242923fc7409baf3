"""Deferred imports: the one helper through which wecviz loads a module only when a path needs it.

Some of wecviz's own modules pull in a heavy optional dependency when imported (the surrogates
import torch, the dashboard imports Panel, HoloViews and Bokeh). A lower-cost caller that needs
them on one path only (``method="sm-mbe"``, ``create_app()``, a benchmark section) defers the import
with :func:`load` instead of a function-level ``import`` statement, so the cost and the reason are
stated in one place and a missing dependency is named. ``tests/test_layering.py`` reads these calls
as import edges and allows no other function-level import of a wecviz module.
"""

from __future__ import annotations

from importlib import import_module
from types import ModuleType


def load(module: str, needed_for: str) -> ModuleType:
    """Import ``module`` (dotted name) now; the first call pays its import time, later ones are a dict look-up.

    Raises:
        ImportError: ``module`` or one of its dependencies cannot be imported; the message names
            ``needed_for`` (what the caller wanted it for) and the underlying error.
    """
    try:
        return import_module(module)
    except ImportError as exc:
        raise ImportError(f"{needed_for} needs {module}, which cannot be imported: {exc}",
                          name=exc.name) from exc


__all__ = ["load"]
