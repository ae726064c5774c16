"""Untrusted input: which files an asset may read, and which files an output may not overwrite.

An asset may use files inside its own folder (for a Poser figure: inside its
``Runtime`` root) and nothing else, unless a folder is allowed explicitly
(``toolkit ... --allow-path DIR``). A reference outside is an
:class:`OutsideRootError` naming the reference; with ``skip_outside`` it is a
warning instead and the reference is left out (``toolkit validate`` reports it
as an ``ASSET_OUTSIDE_ROOT`` finding).

A :func:`session` also records every file the inputs read, so that writing an
output over one of them (a ``.gltf``'s sidecar ``.bin``, a texture) is refused
before anything is written (:func:`check_outputs`).

Example
-------
>>> from toolkit import io, safety
>>> with safety.session(allow=["/assets/shared-textures"]):     # doctest: +SKIP
...     asset = io.read("figure.gltf")
...     io.write(asset, "out.glb")
"""
from __future__ import annotations

import logging
import os
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

from .errors import ReadError, WriteError

log = logging.getLogger(__name__)

#: The finding code of a reference outside the allowed roots.
OUTSIDE_CODE = "ASSET_OUTSIDE_ROOT"


class OutsideRootError(ReadError):
    """A file refers to a file outside the folders it may read."""

    code = OUTSIDE_CODE


@dataclass(frozen=True)
class OutsideReference:
    """A reference that was left out because it points outside the allowed roots."""

    source: str   # the file that holds the reference
    where: str    # the arc, attribute or statement
    target: str   # the path it names, resolved

    def __str__(self) -> str:
        return f"{self.source}: {self.where}: {self.target} is outside the asset's folder; left out"


@dataclass
class Session:
    """What the readers of one command may read, and what they did read.

    Attributes
    ----------
    allow : tuple of Path
        Extra folders (resolved) any asset may read from.
    skip_outside : bool
        Leave references outside the roots out (a warning) instead of failing.
    read : set of Path
        Every file read so far (resolved).
    outside : list of OutsideReference
        The references left out because of ``skip_outside``.
    """

    allow: tuple[Path, ...] = ()
    skip_outside: bool = False
    read: set[Path] = field(default_factory=set)
    outside: list[OutsideReference] = field(default_factory=list)


_SESSION: ContextVar[Session | None] = ContextVar("toolkit_safety_session", default=None)


@contextmanager
def session(allow: Iterable[str | os.PathLike[str]] = (), *, skip_outside: bool = False) -> Iterator[Session]:
    """Within the block, readers confine references to their roots plus ``allow`` and record what they read."""
    current = Session(allow=tuple(Path(a).resolve() for a in allow), skip_outside=skip_outside)
    token = _SESSION.set(current)
    try:
        yield current
    finally:
        _SESSION.reset(token)


def current() -> Session | None:
    """The active :class:`Session`, if any."""
    return _SESSION.get()


def _inside(target: Path, folder: Path) -> bool:
    return target == folder or folder in target.parents


def is_allowed(target: str | os.PathLike[str], root: str | os.PathLike[str]) -> bool:
    """Whether ``target`` (resolved, symlinks followed) lies in ``root`` or an allowed folder."""
    resolved = Path(target).resolve()
    folders = [Path(root).resolve()]
    s = current()
    if s is not None:
        folders += list(s.allow)
    return any(_inside(resolved, f) for f in folders)


def confine(target: str | os.PathLike[str], *, root: str | os.PathLike[str], source: str | os.PathLike[str],
            where: str, reason: str | None = None) -> Path | None:
    """``target`` resolved, if it lies in ``root`` (or an allowed folder); else an error or ``None``.

    Parameters
    ----------
    target : path
        The file a reference names (already joined to the referring file's folder).
    root : path
        The folder the asset may read (the input's folder; a Poser figure's Runtime).
    source : path
        The file holding the reference (named in the error).
    where : str
        The reference: ``"mtllib ../x.mtl"``, ``"subLayers @../other.usda@"``.
    reason : str, optional
        The start of the error message (default: which file is outside which folder).

    Returns
    -------
    Path or None
        ``None`` when the session skips outside references (a warning is logged).

    Raises
    ------
    OutsideRootError
        When ``target`` is outside and outside references are not skipped.
    """
    resolved = Path(target).resolve()
    if is_allowed(resolved, root):
        return resolved
    s = current()
    if s is not None and s.skip_outside:
        ref = OutsideReference(source=str(source), where=where, target=str(resolved))
        s.outside.append(ref)
        log.warning("%s", ref)
        return None
    reason = reason or f"{resolved} is outside the asset's folder {Path(root).resolve()}; refusing to read it"
    raise OutsideRootError(f"{reason} (--allow-path DIR allows a folder, --skip-outside leaves such references "
                           f"out)", path=source, where=where)


def note_read(path: str | os.PathLike[str]) -> None:
    """Record that an input read ``path`` (outputs may not overwrite it)."""
    s = current()
    if s is not None:
        try:
            s.read.add(Path(path).resolve())
        except (OSError, RuntimeError):
            pass


def check_outputs(paths: Iterable[str | os.PathLike[str]]) -> None:
    """Refuse (before anything is written) to write over a file an input of this session read.

    Raises
    ------
    WriteError
        Naming the output and the input it would overwrite.
    """
    s = current()
    if s is None or not s.read:
        return
    for p in paths:
        target = Path(p)
        resolved = target.resolve()
        for source in s.read:
            same = resolved == source
            if not same and target.exists():
                try:
                    same = os.path.samefile(target, source)
                except OSError:
                    same = False
            if same:
                raise WriteError(f"the output would overwrite {source}, which the input reads; choose another "
                                 f"output name or folder", path=target)


def load_json(path: str | os.PathLike[str], *, what: str = "JSON") -> object:
    """The JSON document in ``path``; a ReadError (never a RecursionError or a decoding error) if it is bad.

    ``what`` names the kind of file in the error (``"calibration JSON"``).
    """
    import json

    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except OSError as exc:
        raise ReadError(f"cannot read: {exc.strerror}", path=path) from exc
    except UnicodeDecodeError as exc:
        raise ReadError(f"{what} is not UTF-8 text (byte {exc.start})", path=path) from None
    note_read(path)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ReadError(f"invalid {what}: {exc.msg}", path=path, where=f"line {exc.lineno}") from None
    except RecursionError:
        raise ReadError(f"{what} is nested too deeply", path=path) from None
