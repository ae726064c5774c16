"""``--allow-path`` and ``--skip-outside``: the folders an input may read (see ``docs/security.md``)."""
from __future__ import annotations

import argparse
from contextlib import AbstractContextManager
from pathlib import Path

from .. import safety


def add_safety_options(p: argparse.ArgumentParser) -> None:
    """Add the untrusted-input options to a subcommand that reads assets."""
    g = p.add_argument_group("untrusted input")
    g.add_argument("--allow-path", type=Path, action="append", default=[], metavar="DIR",
                   help="also let assets read files inside DIR (repeatable); by default an asset may only use "
                        "files inside its own folder (a Poser figure: inside its Runtime)")
    g.add_argument("--skip-outside", action="store_true",
                   help="leave references outside the allowed folders out with a warning instead of failing")


def safety_session(args: argparse.Namespace) -> AbstractContextManager[safety.Session]:
    """The :func:`toolkit.safety.session` the parsed options ask for."""
    return safety.session(getattr(args, "allow_path", None) or (),
                          skip_outside=bool(getattr(args, "skip_outside", False)))
