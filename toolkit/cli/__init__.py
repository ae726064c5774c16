"""The ``toolkit`` command line: a thin layer over the library.

Each subcommand lives in its own module with ``add_parser(subparsers)`` and
``run(args) -> int``. Exit codes: 0 ok, 1 findings (validation errors), 2
usage error or unreadable input.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import sys
from typing import Sequence

from .. import __version__
from ..errors import ToolkitError

#: Subcommand modules, in the order ``--help`` lists them.
SUBCOMMANDS = ("bake-points", "batch", "calibrate", "convert", "detect", "info", "inspect", "skeleton", "track",
               "validate")

EXIT_OK = 0
EXIT_FINDINGS = 1
EXIT_USAGE = 2

log = logging.getLogger("toolkit")


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of exiting, so ``main`` returns the code."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageExit(f"{self.prog}: error: {message}", self.format_usage())


class _UsageExit(Exception):
    def __init__(self, message: str, usage: str) -> None:
        super().__init__(message)
        self.usage = usage


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    parser = _Parser(prog="toolkit", description="Rigged virtual humans to UsdSkel and glTF 2.0 skins.")
    parser.add_argument("--version", action="version", version=f"toolkit {__version__}")
    verbosity = parser.add_mutually_exclusive_group()
    verbosity.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    verbosity.add_argument("-q", "--quiet", action="store_true", help="errors only")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in SUBCOMMANDS:
        module = importlib.import_module(f".{name.replace('-', '_')}", __name__)
        module.add_parser(sub)
    return parser


def _configure_logging(verbose: int, quiet: bool) -> None:
    level = logging.ERROR if quiet else (logging.WARNING, logging.INFO, logging.DEBUG)[min(verbose, 2)]
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("toolkit: %(levelname)s: %(message)s"))
    log.handlers[:] = [handler]
    log.setLevel(level)
    log.propagate = False


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI and return its exit code (never raises for bad input)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except _UsageExit as exc:
        sys.stderr.write(exc.usage)
        print(exc, file=sys.stderr)
        return EXIT_USAGE
    except SystemExit as exc:  # --help and --version
        return int(exc.code or 0)
    _configure_logging(args.verbose, args.quiet)
    if not args.command:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    from .safety_options import safety_session

    try:
        with safety_session(args):
            return int(args.run(args))
    except ToolkitError as exc:
        print(f"toolkit {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"toolkit {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug, not bad input: one line, the traceback only with --verbose
        if args.verbose:
            raise
        print(f"toolkit {args.command}: internal error: {type(exc).__name__}: {exc} (run with -v for the "
              f"traceback)", file=sys.stderr)
        return EXIT_USAGE
