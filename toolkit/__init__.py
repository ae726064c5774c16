"""toolkit: rigged virtual humans to UsdSkel and glTF 2.0 skins.

``toolkit.read(path)`` and ``toolkit.write(asset, path)`` are :func:`toolkit.io.read`
and :func:`toolkit.io.write`; format modules load on first use.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:  # pragma: no cover
    from .model import Asset


def read(path: Any, **options: Any) -> "Asset":
    """Read any supported asset (see :func:`toolkit.io.read`)."""
    from . import io

    return io.read(path, **options)


def write(asset: "Asset", path: Any, **options: Any) -> None:
    """Write an asset in the format of ``path``'s extension (see :func:`toolkit.io.write`)."""
    from . import io

    io.write(asset, path, **options)
