"""Sub-commands of the ``wecviz`` CLI (one module each; see :mod:`wecviz.cli`)."""
