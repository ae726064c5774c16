"""Format IO around the model: one module per format, a registry by file extension.

Each format module ends with a visible ``register_format(...)`` call. Modules
are imported on first use, so ``import toolkit`` stays light: reading or
writing one file imports only the module of its extension
(:data:`BUILTIN_EXTENSIONS`); :func:`formats` imports them all.

Example
-------
>>> from toolkit import io
>>> asset = io.read("figure.glb")          # doctest: +SKIP
>>> io.write(asset, "figure.usda")          # doctest: +SKIP
"""
from __future__ import annotations

import importlib
import os
import struct
import sys
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from ..errors import InvalidInputError, ReadError, ToolkitError, UsageError, ValidationError, WriteError
from ..model import Asset
from ._atomic import write_files_atomically

__all__ = ["Format", "format_for", "formats", "read", "read_while_loading", "register_format", "write",
           "write_files_atomically"]

#: Modules that register the built-in formats.
BUILTIN_FORMAT_MODULES = ("toolkit.io.gltf", "toolkit.io.usd", "toolkit.io.obj", "toolkit.io.poser",
                          "toolkit.io.bvh", "toolkit.io.fbx")
#: Extension -> the built-in module that registers it, so one file's format loads without the others.
BUILTIN_EXTENSIONS = {".gltf": "toolkit.io.gltf", ".glb": "toolkit.io.gltf", ".usd": "toolkit.io.usd",
                      ".usda": "toolkit.io.usd", ".usdc": "toolkit.io.usd", ".usdz": "toolkit.io.usd",
                      ".obj": "toolkit.io.obj", ".cr2": "toolkit.io.poser", ".crz": "toolkit.io.poser",
                      ".bvh": "toolkit.io.bvh", ".fbx": "toolkit.io.fbx"}


@dataclass(frozen=True)
class Format:
    """A file format: its name, extensions, and reader/writer callables."""

    name: str
    extensions: tuple[str, ...]
    reader: Callable[..., Asset] | None
    writer: Callable[..., None] | None
    #: Modules its writer imports on first use that take a noticeable time to load (OpenUSD's):
    #: :func:`read_while_loading` imports them while the input is read.
    writer_libraries: tuple[str, ...] = ()


_FORMATS: dict[str, Format] = {}
_loaded = False


def register_format(name: str, extensions: tuple[str, ...], *,
                    reader: Callable[..., Asset] | None = None,
                    writer: Callable[..., None] | None = None, writer_libraries: tuple[str, ...] = ()) -> None:
    """Register a format for ``extensions`` (lower case, with the dot).

    ``writer_libraries``: modules the writer imports lazily and that are slow to load (see
    :func:`read_while_loading`).
    """
    fmt = Format(name=name, extensions=tuple(extensions), reader=reader, writer=writer,
                 writer_libraries=tuple(writer_libraries))
    for ext in fmt.extensions:
        _FORMATS[ext] = fmt


def _import_builtin(module: str) -> None:
    try:
        importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name != module:
            raise


def _ensure_loaded(ext: str | None = None) -> None:
    """Import the built-in format modules: only the one of ``ext`` when it is a built-in extension."""
    global _loaded
    if _loaded:
        return
    if ext is not None and ext in BUILTIN_EXTENSIONS:
        if ext not in _FORMATS:
            _import_builtin(BUILTIN_EXTENSIONS[ext])
        return
    for module in BUILTIN_FORMAT_MODULES:
        _import_builtin(module)
    _loaded = True


def formats() -> dict[str, Format]:
    """Extension -> format, for every registered format."""
    _ensure_loaded()
    return dict(_FORMATS)


def _extension(path: Path) -> str:
    return path.suffix.lower()


def format_for(path: str | os.PathLike[str], *, for_writing: bool = False) -> Format:
    """The registered format of ``path`` by extension, or a clear error listing the choices."""
    path = Path(path)
    ext = _extension(path)
    _ensure_loaded(ext)
    fmt = _FORMATS.get(ext)
    if fmt is None or (fmt.writer if for_writing else fmt.reader) is None:
        _ensure_loaded()   # for the list of choices
    usable = sorted(e for e, f in _FORMATS.items() if (f.writer if for_writing else f.reader))
    if fmt is None or (fmt.writer if for_writing else fmt.reader) is None:
        kind = "written" if for_writing else "read"
        error = WriteError if for_writing else ReadError
        raise error(f"unknown format {ext or '(no extension)'!r}: files that can be {kind} are "
                    f"{', '.join(usable)}", path=path)
    return fmt


def read(path: str | os.PathLike[str], **options: Any) -> Asset:
    """Read an asset from ``path``; the format comes from the extension.

    ``options`` go to the format's reader (e.g. ``fps=``, ``strict=``,
    ``max_influences=``; ``geometry=``, ``scale=``, ``rest=`` for Poser figures);
    readers ignore the options they do not know. Bad input raises a
    :class:`toolkit.errors.ReadError` naming the file and the place in it.

    Example
    -------
    >>> import toolkit
    >>> asset = toolkit.read("fixtures/humanoid-wave.glb")
    >>> asset.skeleton.joint_count, len(asset.animations)
    (56, 1)
    """
    path, fmt = _readable(path)
    return _read(fmt, path, options)


#: Larger inputs are read in this process by :func:`read_while_loading`: the asset would be pickled
#: and held twice while it crosses, for a gain that does not grow with the file (the libraries' import).
CHILD_READ_MAX_BYTES = 256 * 2**20


def read_while_loading(path: str | os.PathLike[str], outputs: Sequence[str | os.PathLike[str]] = (), *,
                       libraries: Sequence[str] = (), **options: Any) -> Asset:
    """:func:`read`, while the libraries the writers of ``outputs`` need (and ``libraries``) are imported beside it.

    A fresh process that reads, say, a Poser figure and writes USD spends 0.17-0.2 s importing
    OpenUSD before it can write. Where a child process can be forked (Linux, no other thread
    running), the file is read in the child, on the other core, while this process imports the
    writers' :attr:`Format.writer_libraries`; the asset comes back pickled, the child's log
    records and :mod:`toolkit.safety` records are replayed here, and its errors are raised here.
    If the child dies without a result, the file is read again here. Otherwise (nothing to load,
    no fork, ``TOOLKIT_READ_IN_PROCESS=1``) this is :func:`read`.
    """
    path, fmt = _readable(path)
    from . import _child

    to_load = [m for m in dict.fromkeys(libraries) if m not in sys.modules]
    for output in outputs:
        try:
            writer = format_for(output, for_writing=True)
        except ToolkitError:
            continue   # the write reports it, after the read as before
        if writer is not fmt:
            to_load += [m for m in writer.writer_libraries if m not in sys.modules and m not in to_load]
    if not to_load or not _child.can_fork() or path.stat().st_size > CHILD_READ_MAX_BYTES:
        return _read(fmt, path, options)

    def load() -> None:
        for module in to_load:
            try:
                importlib.import_module(module)
            except Exception:   # noqa: BLE001 - the writer reports it (MissingDependencyError) when it runs
                return

    result = _child.run(_read, fmt, path, options, beside=load)
    if isinstance(result, _child.ChildDied):
        return _read(fmt, path, options)
    return result


def _readable(path: str | os.PathLike[str]) -> tuple[Path, Format]:
    """``path`` and its reading format, or the error :func:`read` raises for an unknown or missing file."""
    path = Path(path)
    fmt = format_for(path)
    if not path.is_file():
        raise ReadError("no such file", path=path)
    return path, fmt


def _read(fmt: Format, path: Path, options: dict[str, Any]) -> Asset:
    assert fmt.reader is not None  # format_for checked it
    from .. import safety

    safety.note_read(path)
    try:
        return fmt.reader(path, **options)
    except ValidationError as exc:
        # The model's own checks (NaN points, bad weights, limits) while reading: the input is unreadable.
        raise InvalidInputError(exc.message, path=exc.path or path, where=exc.where) from exc
    except ToolkitError as exc:
        if exc.path is None:
            # The model's own checks do not know the file.
            raise type(exc)(exc.message, path=path, where=exc.where) from exc
        raise
    except (ValueError, IndexError, KeyError, TypeError, AttributeError, OverflowError, UnicodeError,
            struct.error, zlib.error, RecursionError, MemoryError) as exc:
        # The last line of defence against malformed input a reader did not anticipate.
        raise ReadError(f"malformed {fmt.name} file ({type(exc).__name__}: {exc})", path=path) from exc


def write(asset: Asset, path: str | os.PathLike[str], **options: Any) -> None:
    """Write ``asset`` to ``path`` atomically; the format comes from the extension.

    Example
    -------
    >>> import tempfile, pathlib, toolkit
    >>> from toolkit.creation import humanoid
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "figure.usda"
    >>> toolkit.write(humanoid(), out)
    >>> toolkit.read(out).skeleton.joint_count
    56
    """
    if not isinstance(asset, Asset):
        raise UsageError(f"expected an Asset, got {type(asset).__name__}")
    fmt = format_for(path, for_writing=True)
    assert fmt.writer is not None  # format_for checked it
    from .. import safety

    safety.check_outputs([path])
    fmt.writer(asset, Path(path), **options)
