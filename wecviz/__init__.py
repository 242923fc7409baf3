"""wecviz: design wave-energy-converter farms with exact and surrogate hydrodynamics.

The package follows the data flow of the physics:
site -> waves -> hydrodynamics -> dynamics -> metrics -> optimisation -> dashboard.
Conventions (time factor, wave direction, phase reference, units) live in
:mod:`wecviz.conventions` and ``docs/conventions.md``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("wecviz")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+source"

__all__ = ["__version__"]
