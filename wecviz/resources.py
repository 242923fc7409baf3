"""Where the package's shipped data lives: site series, surrogate models, validation records.

The repository keeps them in its top-level ``data/`` folder; the wheel carries the same
files as ``wecviz/_data/`` (``pyproject.toml`` maps the subpackage ``wecviz._data`` onto
``data/``). :func:`data_path` finds them through :mod:`importlib.resources` relative to the
imported ``wecviz`` package, so an installed wheel reads its own copy and a checkout (editable
install, or ``PYTHONPATH`` pointing at it) reads its own ``data/`` folder, never another one.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

PACKAGED_DATA = "_data"
"""Folder inside the installed package that holds the shipped copy of ``data/``."""


def data_dir() -> Path:
    """The shipped data folder: ``<site-packages>/wecviz/_data`` or ``<checkout>/data``.

    Raises:
        TypeError: ``wecviz`` is imported from a zip archive, not from files on disk.
    """
    package = files("wecviz")
    if not isinstance(package, Path):
        raise TypeError(f"wecviz is imported from {package}, not a folder; install it as files on disk to read its data")
    installed = package / PACKAGED_DATA
    return installed if installed.is_dir() else package.parent / "data"


def data_path(*parts: str) -> Path:
    """A path inside the shipped data folder, e.g. ``data_path("sites", "sites.json")``."""
    return data_dir().joinpath(*parts)
