"""toolkit: rigged virtual humans to UsdSkel and glTF 2.0 skins.

The public API is :data:`__all__`; everything else lives in the subpackages
(:mod:`toolkit.model`, :mod:`toolkit.ops`, :mod:`toolkit.io`,
:mod:`toolkit.capture`, :mod:`toolkit.pipeline`). ``import toolkit`` imports
nothing heavy: each name loads its module on first use.

Example
-------
>>> import toolkit
>>> from toolkit.creation import humanoid
>>> figure = humanoid()
>>> figure.skeleton.joint_count
56
>>> report = toolkit.validate(figure)
>>> report.ok
True
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

__all__ = ["read", "write", "convert", "Animation", "Asset", "BlendShape", "Camera", "EulerTracks", "Material",
           "Mesh", "Skeleton", "Skin", "skin", "forward_kinematics", "bake_tracks", "compensate", "retarget",
           "validate", "Inspector", "track", "__version__"]

#: Public name -> (module, attribute), imported on first access.
_LAZY = {
    "read": ("toolkit.io", "read"),
    "write": ("toolkit.io", "write"),
    "convert": ("toolkit.pipeline", "convert"),
    "Animation": ("toolkit.model", "Animation"),
    "Asset": ("toolkit.model", "Asset"),
    "BlendShape": ("toolkit.model", "BlendShape"),
    "Camera": ("toolkit.model", "Camera"),
    "EulerTracks": ("toolkit.model.tracks", "EulerTracks"),
    "Material": ("toolkit.model", "Material"),
    "Mesh": ("toolkit.model", "Mesh"),
    "Skeleton": ("toolkit.model", "Skeleton"),
    "Skin": ("toolkit.model", "Skin"),
    "skin": ("toolkit.ops.lbs", "skin_asset"),
    "forward_kinematics": ("toolkit.ops.fk", "forward_kinematics"),
    "bake_tracks": ("toolkit.ops.bake", "bake_tracks"),
    "compensate": ("toolkit.ops.compensate", "compensate"),
    "retarget": ("toolkit.ops.retarget", "retarget"),
    "validate": ("toolkit.ops.validate", "validate_asset"),
    "Inspector": ("toolkit.inspector", "Inspector"),
    "track": ("toolkit.capture.pipeline", "capture_tracks"),
}

if TYPE_CHECKING:  # pragma: no cover
    from .capture.pipeline import capture_tracks as track
    from .inspector import Inspector
    from .io import read, write
    from .model import Animation, Asset, BlendShape, Camera, Material, Mesh, Skeleton, Skin
    from .model.tracks import EulerTracks
    from .ops.bake import bake_tracks
    from .ops.compensate import compensate
    from .ops.fk import forward_kinematics
    from .ops.lbs import skin_asset as skin
    from .ops.retarget import retarget
    from .ops.validate import validate_asset as validate
    from .pipeline import convert


def __getattr__(name: str) -> Any:
    try:
        module, attribute = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'toolkit' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
