"""The ``wecviz`` command line: thin sub-commands over the library.

Each sub-command lives in :mod:`wecviz.commands` as a module exposing
``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``. Modules
import their heavy dependencies inside ``run`` so that ``wecviz --help`` and
light commands start quickly.

One error path: every expected failure (bad option, bad file, bad design or site
data, missing dependency or trained models, resource cap) ends as ONE line on stderr,
``wecviz <cmd>: error: <culprit>: <what is wrong and what is allowed>``, with exit
code 2. Anything else is a bug: one line saying so, the traceback only with
``--debug``, exit code 1. A closed output pipe (``--json | head``) ends quietly.

Exit codes: 0 success, 1 bug (unexpected exception), 2 bad input, 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback
from collections.abc import Sequence

from wecviz import __version__
from wecviz.design import DesignError
from wecviz.hydro.providers import ModelsUnavailable
from wecviz.sites import SiteDataError

COMMANDS: tuple[str, ...] = ("hydro", "sites", "site", "train", "distill", "validate", "evaluate", "optimize", "study", "bench")
"""Sub-command names; each maps to the module ``wecviz.commands.<name>``."""

MAX_DEVICES: int = 200
"""Most devices in one design the CLI accepts (dense n x n solves beyond this take minutes)."""
MAX_OMEGA: int = 2000
"""Most frequencies in one grid the CLI accepts (memory grows as n_omega (n N)^2)."""


class UsageError(ValueError):
    """Bad command-line input; exit code 2.

    Args:
        culprit: the option, file or field at fault (e.g. ``"--n-omega"``,
            ``"design.json: radius"``); when ``message`` is omitted, the whole message,
            which then starts with the culprit.
        message: what is wrong and what is allowed.

    Attributes:
        culprit: the culprit given separately, else None.
    """

    def __init__(self, culprit: str, message: str | None = None):
        self.culprit = culprit if message is not None else None
        super().__init__(culprit if message is None else f"{culprit}: {message}")


def _expected_message(exc: BaseException) -> str | None:
    """``<culprit>: <what is wrong>`` for an expected failure, or None when ``exc`` is a bug."""
    if isinstance(exc, (UsageError, DesignError, SiteDataError)):  # their messages name the field
        return str(exc)
    if isinstance(exc, ModelsUnavailable):
        return f"--method: {exc}"
    if isinstance(exc, ImportError) and exc.name and exc.name.split(".")[0] != "wecviz":
        package = exc.name.split(".")[0]
        return f"missing dependency {package!r}: install it (pip install {package})"
    if isinstance(exc, MemoryError):
        return "out of memory; use fewer frequencies, devices or bins"
    return None


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``wecviz <cmd>: error: ...``, exit 2) instead of usage + error."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """Assemble the top-level parser with every sub-command."""
    parser = _Parser(prog="wecviz", description="Wave energy converter farm design.")
    parser.add_argument("--version", action="version", version=f"wecviz {__version__}")
    parser.add_argument("--debug", action="store_true", help="print the traceback of unexpected errors")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    parser.set_defaults(_parsers={})
    for name in COMMANDS:
        module = importlib.import_module(f"wecviz.commands.{name.replace('-', '_')}")
        cmd = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(cmd)
        cmd.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                         help="print the traceback of unexpected errors")
        cmd.set_defaults(_run=module.run)
        parser.get_default("_parsers")[name] = cmd
    return parser


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _quiet_stdout() -> None:
    """After a closed pipe: point stdout at /dev/null so the interpreter's final flush stays silent."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout without a file descriptor (pytest capture)
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``wecviz`` console script."""
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # reported by the sub-command, so the message names it
        args._parsers[args.command].error(f"unrecognized arguments: {' '.join(unknown)}")
    prefix = f"wecviz {args.command}"
    try:
        code = int(args._run(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return code
    except KeyboardInterrupt:
        print(f"{prefix}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        _quiet_stdout()
        return 0
    except Exception as exc:  # noqa: BLE001 -- the one place that reports failures
        message = _expected_message(exc)
        if message is not None:
            print(f"{prefix}: error: {_one_line(message)}", file=sys.stderr)
            return 2
        if getattr(args, "debug", False):
            traceback.print_exc()
        print(f"{prefix}: bug: unexpected {type(exc).__name__}: {_one_line(exc)} "
              "(please report it; rerun with --debug for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
