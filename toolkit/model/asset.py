"""Asset: everything one file holds, in the toolkit's conventions."""
from __future__ import annotations

from os import PathLike

from dataclasses import dataclass, field
from typing import Any

from ..errors import UsageError, ValidationError
from .animation import Animation
from .mesh import Mesh
from .skeleton import Skeleton
from .skin import Skin


@dataclass(frozen=True, eq=False)
class Asset:
    """A rigged figure: a skeleton, meshes with their skins, and animation clips.

    Parameters
    ----------
    skeleton : Skeleton, optional
        ``None`` for a static mesh.
    meshes : tuple of Mesh
    skins : tuple of (Skin or None)
        One entry per mesh; ``None`` for a mesh that is not skinned.
    animations : tuple of Animation
        Clips over ``skeleton``'s joints.
    metadata : dict
        ``source`` (path), ``source_format``, ``units``, ``up_axis`` of the
        source, and importer reports.
    """

    skeleton: Skeleton | None = None
    meshes: tuple[Mesh, ...] = ()
    skins: tuple[Skin | None, ...] = ()
    animations: tuple[Animation, ...] = ()
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        meshes = tuple(self.meshes)
        skins = tuple(self.skins) if self.skins else (None,) * len(meshes)
        animations = tuple(self.animations)
        if len(skins) != len(meshes):
            raise ValidationError(f"{len(skins)} skins for {len(meshes)} meshes; pass one "
                                  f"(or None) per mesh")
        for i, (mesh, skin) in enumerate(zip(meshes, skins)):
            if skin is None:
                continue
            if self.skeleton is None:
                raise ValidationError("a skinned mesh needs a skeleton", where=f"mesh {mesh.name!r}")
            if skin.vertex_count != mesh.vertex_count:
                raise ValidationError(f"skin has {skin.vertex_count} vertices, mesh has "
                                      f"{mesh.vertex_count}", where=f"mesh {i} {mesh.name!r}")
            if skin.joint_indices.size and (skin.joint_indices.min() < 0 or
                                            skin.joint_indices.max() >= self.skeleton.joint_count):
                raise ValidationError(f"skin joint indices outside 0..{self.skeleton.joint_count - 1}",
                                      where=f"mesh {i} {mesh.name!r}")
        for clip in animations:
            if self.skeleton is None or clip.joint_count != self.skeleton.joint_count:
                raise ValidationError(f"animation has {clip.joint_count} joints, skeleton has "
                                      f"{0 if self.skeleton is None else self.skeleton.joint_count}",
                                      where=f"animation {clip.name!r}")
        object.__setattr__(self, "meshes", meshes)
        object.__setattr__(self, "skins", skins)
        object.__setattr__(self, "animations", animations)

    def clip_index(self, clip: str | int | None, *, path: str | PathLike[str] | None = None) -> int:
        """Index into :attr:`animations` of a clip given by name or 0-based index (``None``: the first).

        Raises
        ------
        UsageError
            Listing the clips, when there is no such clip.
        """
        names = [c.name for c in self.animations]
        if clip is None and names:
            return 0
        if isinstance(clip, str) and clip in names:
            return names.index(clip)
        text = str(clip)
        if text.isdigit() and int(text) < len(names):
            return int(text)
        listed = ", ".join(f"{i}: {n!r}" for i, n in enumerate(names)) or "none"
        raise UsageError(f"--clip {clip!r}: the file's clips are {listed}", path=path)
