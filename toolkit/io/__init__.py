"""Format IO around the model: one module per format, a registry by file extension.

Each format module ends with a visible ``register_format(...)`` call. Modules
are imported on first use, so ``import toolkit`` stays light.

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
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..errors import InvalidInputError, ReadError, ToolkitError, UsageError, ValidationError, WriteError
from ..model import Asset

#: Modules that register the built-in formats.
BUILTIN_FORMAT_MODULES = ("toolkit.io.gltf", "toolkit.io.usd", "toolkit.io.obj", "toolkit.io.poser",
                          "toolkit.io.bvh", "toolkit.io.fbx")


@dataclass(frozen=True)
class Format:
    """A file format: its name, extensions, and reader/writer callables."""

    name: str
    extensions: tuple[str, ...]
    reader: Callable[..., Asset] | None
    writer: Callable[..., None] | None


_FORMATS: dict[str, Format] = {}
_loaded = False


def register_format(name: str, extensions: tuple[str, ...], *,
                    reader: Callable[..., Asset] | None = None,
                    writer: Callable[..., None] | None = None) -> None:
    """Register a format for ``extensions`` (lower case, with the dot)."""
    fmt = Format(name=name, extensions=tuple(extensions), reader=reader, writer=writer)
    for ext in fmt.extensions:
        _FORMATS[ext] = fmt


def _ensure_loaded() -> None:
    global _loaded
    if not _loaded:
        for module in BUILTIN_FORMAT_MODULES:
            try:
                importlib.import_module(module)
            except ModuleNotFoundError as exc:
                if exc.name != module:
                    raise
        _loaded = True


def formats() -> dict[str, Format]:
    """Extension -> format, for every registered format."""
    _ensure_loaded()
    return dict(_FORMATS)


def _extension(path: Path) -> str:
    return path.suffix.lower()


def format_for(path: str | os.PathLike[str], *, for_writing: bool = False) -> Format:
    """The registered format of ``path`` by extension, or a clear error listing the choices."""
    _ensure_loaded()
    path = Path(path)
    ext = _extension(path)
    fmt = _FORMATS.get(ext)
    usable = sorted(e for e, f in _FORMATS.items() if (f.writer if for_writing else f.reader))
    if fmt is None or (fmt.writer if for_writing else fmt.reader) is None:
        kind = "written" if for_writing else "read"
        error = WriteError if for_writing else ReadError
        raise error(f"unknown format {ext or '(no extension)'!r}: files that can be {kind} are "
                    f"{', '.join(usable)}", path=path)
    return fmt


def read(path: str | os.PathLike[str], **options: Any) -> Asset:
    """Read an asset from ``path``; the format comes from the extension."""
    path = Path(path)
    fmt = format_for(path)
    if not path.is_file():
        raise ReadError("no such file", path=path)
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
    """Write ``asset`` to ``path`` atomically; the format comes from the extension."""
    if not isinstance(asset, Asset):
        raise UsageError(f"expected an Asset, got {type(asset).__name__}")
    fmt = format_for(path, for_writing=True)
    from .. import safety

    safety.check_outputs([path])
    fmt.writer(asset, Path(path), **options)
