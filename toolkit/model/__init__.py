"""The canonical in-memory model: plain dataclasses over numpy arrays.

Readers produce an :class:`Asset`; writers consume one; operations are pure
functions from model objects to model objects. This package imports numpy
and the standard library only.
"""
from .animation import Animation
from .asset import Asset
from .blendshape import BlendShape, Inbetween
from .camera import Camera
from .mesh import Material, Mesh
from .skeleton import Skeleton, depth_levels, local_to_world
from .skin import Skin

__all__ = ["Animation", "Asset", "BlendShape", "Camera", "Inbetween", "Material", "Mesh", "Skeleton", "Skin", "depth_levels",
           "local_to_world"]
