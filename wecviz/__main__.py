"""``python -m wecviz`` runs the command line."""

import sys

from wecviz.cli import main

sys.exit(main())
