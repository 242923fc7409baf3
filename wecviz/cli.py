"""The ``wecviz`` command line: thin sub-commands over the library.

Each sub-command lives in :mod:`wecviz.commands` as a module exposing
``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``. Modules
import their heavy dependencies inside ``run`` so that ``wecviz --help`` and
light commands start quickly.

Exit codes: 0 success, 1 runtime failure, 2 bad arguments (one-line message
naming the argument).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

COMMANDS: tuple[str, ...] = ("hydro", "sites", "site", "train", "validate", "evaluate", "optimize", "study", "bench")
"""Sub-command names; each maps to the module ``wecviz.commands.<name>``."""


class UsageError(ValueError):
    """Bad command-line input; the message names the argument. Exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    """Assemble the top-level parser with every sub-command."""
    from wecviz import __version__

    parser = argparse.ArgumentParser(prog="wecviz", description="Wave energy converter farm design.")
    parser.add_argument("--version", action="version", version=f"wecviz {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(f"wecviz.commands.{name.replace('-', '_')}")
        cmd = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``wecviz`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except UsageError as exc:
        print(f"wecviz {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"wecviz {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
