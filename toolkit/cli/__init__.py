"""The ``toolkit`` command line: a thin layer over the library.

Each subcommand lives in its own module with ``add_parser(subparsers)`` and
``run(args) -> int``; that module is the one place its options are declared.
Only the module of the command being run is imported (``toolkit skeleton``
does not load OpenUSD, pygltflib or scipy); ``toolkit --help`` lists the
commands from the static :data:`COMMANDS` table. Exit codes: 0 ok, 1 findings
(validation errors), 2 usage error or unreadable input.
"""
from __future__ import annotations

import argparse
import gc
import importlib
import logging
import os
import sys
from typing import Sequence

from .. import __version__
from ..errors import ToolkitError

# Before anything imports numpy (it reads this once, at its import; nothing above imports it): no
# transparent huge pages for numpy's arrays. numpy madvises every array of 4 MiB and more for them;
# where the kernel's THP defrag is "madvise", each such first touch may compact memory and clears
# 2 MiB at once, and on a virtual machine whose free memory the host has taken back this cost 1-3 s
# of system time per 50k-vertex bake (bake-points 2.5 s wall with, 1.3 s without). A user's own
# setting wins. See docs/performance.md ("Huge pages").
os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
# One OpenBLAS thread (read when numpy loads OpenBLAS). The toolkit's products are small or
# memory-bound (the LBS product of a vertex block runs over the few joints it uses): a second
# thread made the chunked bake no faster on an idle machine, and it spins in blas_thread_server
# while waiting, so on a shared one it cost up to 0.5 s of CPU per 50k-vertex bake.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

#: glibc malloc settings of a command (bytes): blocks below ``M_MMAP_THRESHOLD`` come from the heap,
#: and up to ``M_TRIM_THRESHOLD`` of freed heap stays with the process for reuse.
MALLOC_SETTINGS = {"M_MMAP_THRESHOLD": 64 * 2**20, "M_TRIM_THRESHOLD": 256 * 2**20}
#: The commands :func:`tune_malloc` is applied to: the asset commands. Not the capture ones: a two-video
#: ``track`` ran no faster with it and peaked 83 MiB higher (its detector's threads keep their own heaps).
MALLOC_TUNED_COMMANDS = frozenset({"bake-points", "batch", "convert", "info", "inspect", "validate"})
_MALLOPT_CODES = {"M_TRIM_THRESHOLD": -1, "M_MMAP_THRESHOLD": -3}

#: Command name -> (module under ``toolkit.cli``, the one-line help ``toolkit --help`` shows), in the order
#: ``--help`` lists them. The help must be the one the module's ``add_parser`` gives (a test checks it).
COMMANDS: dict[str, tuple[str, str]] = {
    "bake-points": ("bake_points", "write the skinned mesh as time-sampled points (.usd*, .npz)"),
    "batch": ("batch", "convert (and validate) a manifest or a folder of assets"),
    "calibrate": ("calibrate", "calibrate the front and side cameras from a chessboard"),
    "convert": ("convert", "convert an asset between formats (by file extension)"),
    "detect": ("detect", "videos of a person -> OpenPose-style keypoint JSON per frame"),
    "info": ("info", "print what a file holds once imported"),
    "inspect": ("inspect", "render a skinned asset: weights, skeleton, motion (pyvista)"),
    "skeleton": ("skeleton", "print the canonical 56-bone skeleton"),
    "track": ("track", "calibrated views (videos or keypoints of a person) -> joint-angle tracks"),
    "validate": ("validate", "check rigged assets (weights, skeleton, animation, format rules)"),
}
#: Subcommand names, in the order ``--help`` lists them.
SUBCOMMANDS = tuple(COMMANDS)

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


def command_module(name: str):
    """The module of subcommand ``name`` (imported now)."""
    return importlib.import_module(f".{COMMANDS[name][0]}", __name__)


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; every subcommand registered, or only ``only`` (the others by name and help).

    With ``only``, the other commands are placeholders without options, so that
    ``--help`` lists them and argparse still names the valid choices; only
    ``only``'s module is imported.
    """
    parser = _Parser(prog="toolkit", description="Rigged virtual humans to UsdSkel and glTF 2.0 skins.")
    parser.add_argument("--version", action="version", version=f"toolkit {__version__}")
    verbosity = parser.add_mutually_exclusive_group()
    verbosity.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    verbosity.add_argument("-q", "--quiet", action="store_true", help="errors only")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, (_, help_text) in COMMANDS.items():
        if only is None or name == only:
            command_module(name).add_parser(sub)
        else:
            sub.add_parser(name, help=help_text, add_help=False)
    return parser


def _command_in(argv: Sequence[str]) -> str | None:
    """The subcommand ``argv`` names: its first word that is not a top-level option (None without one)."""
    for word in argv:
        if word == "--":
            return None
        if word.startswith("-"):
            continue
        return word if word in COMMANDS else None
    return None


def _configure_logging(verbose: int, quiet: bool) -> None:
    level = logging.ERROR if quiet else (logging.WARNING, logging.INFO, logging.DEBUG)[min(verbose, 2)]
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("toolkit: %(levelname)s: %(message)s"))
    log.handlers[:] = [handler]
    log.setLevel(level)
    log.propagate = False


def tune_malloc() -> bool:
    """Apply :data:`MALLOC_SETTINGS` with glibc's ``mallopt``; False where it is not glibc or the user set their own.

    By default glibc gives every block of 128 KiB and more its own mapping, returned to the system
    when freed, and trims the heap as soon as 128 KiB are free at its top; the next block of that size
    then faults its pages in again, zeroed by the kernel. OpenUSD's .usda parser and numpy's
    temporaries do that thousands of times: a 50k-vertex bake took 55,000 page faults and 0.3 s of
    system time, 36,000 and 0.15-0.2 s with these settings (docs/performance.md, "Memory allocator").
    ``MALLOC_MMAP_THRESHOLD_``, ``MALLOC_TRIM_THRESHOLD_`` or ``GLIBC_TUNABLES`` in the environment win.
    """
    if any(name in os.environ for name in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "GLIBC_TUNABLES")):
        return False
    try:
        if not os.confstr("CS_GNU_LIBC_VERSION"):
            return False
    except (ValueError, OSError, AttributeError):   # not glibc (musl, macOS, Windows)
        return False
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    return all(mallopt(_MALLOPT_CODES[name], value) == 1 for name, value in MALLOC_SETTINGS.items())


def console() -> None:
    """The ``toolkit`` command (and ``python -m toolkit``): :func:`main`, then the process ends at once.

    When a command returns, its outputs are closed and renamed into place; what is left of a normal
    exit is the interpreter freeing its objects one by one (OpenUSD's layers, types and plugins,
    numpy's arrays): 0.05 s of a 50k-vertex convert. So the standard streams and log handlers are
    flushed and the process exits with ``os._exit`` and main's code. Library callers use :func:`main`.
    """
    code = main()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (``toolkit info | head``) or a closed stream
            pass
    logging.shutdown()
    os._exit(code)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI and return its exit code (never raises for bad input)."""
    program = argv is None  # run as the program (a caller passing argv keeps its collector as it was)
    argv = sys.argv[1:] if argv is None else list(argv)
    # No cyclic collection while the command's modules load and, for the program, what they made
    # (functions, classes, numpy's among them: kept for the process) set aside from later collections
    # by gc.freeze: young and middle collections scanning them were 8 ms of a Poser conversion.
    collecting = gc.isenabled()
    gc.disable()
    try:
        parser = build_parser(only=_command_in(argv) or "")
    except ToolkitError as exc:  # e.g. a data file missing from a broken installation
        print(f"toolkit: error: {exc}", file=sys.stderr)
        return exc.exit_code
    finally:
        if program:
            gc.freeze()
        if collecting:
            gc.enable()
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
    if args.command in MALLOC_TUNED_COMMANDS:
        tune_malloc()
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
