"""Skeleton: joint names, hierarchy, rest and bind transforms."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..errors import ValidationError
from ..limits import limit
from ._arrays import frozen_array


def depth_levels(parents: np.ndarray) -> list[np.ndarray]:
    """Joint indices grouped by depth in the hierarchy: roots first, then their children, ...

    Parameters
    ----------
    parents : array_like of int, shape (J,)
        Parents-first parent indices, -1 for roots.
    """
    parents = np.asarray(parents)
    depth = np.zeros(parents.shape[0], dtype=np.int64)
    for i, p in enumerate(parents):
        if p >= 0:
            depth[i] = depth[p] + 1
    return [np.nonzero(depth == d)[0] for d in range(int(depth.max(initial=0)) + 1)]


def local_to_world(parents: np.ndarray, local: np.ndarray) -> np.ndarray:
    """World transforms from joint-local ones: ``world[i] = world[parents[i]] @ local[i]``.

    The paper's eq. 8. One batched matrix product per depth level of the
    hierarchy, vectorized over any leading axes (frames), never a loop over
    frames.

    Parameters
    ----------
    parents : array_like of int, shape (J,)
        Parents-first parent indices, -1 for roots.
    local : array_like, shape (..., J, 4, 4)

    Returns
    -------
    numpy.ndarray, shape (..., J, 4, 4)
    """
    parents = np.asarray(parents)
    local = np.asarray(local, dtype=np.float64)
    world = np.empty_like(local)
    for level in depth_levels(parents):
        par = parents[level]
        roots = par < 0
        if np.any(roots):
            world[..., level[roots], :, :] = local[..., level[roots], :, :]
        kids = level[~roots]
        if kids.size:
            with np.errstate(over="ignore", invalid="ignore"):  # overflow shows as Inf, which callers check
                world[..., kids, :, :] = world[..., parents[kids], :, :] @ local[..., kids, :, :]
    return world


def unique_names(names: list[str]) -> list[str]:
    """``names`` with repeats made unique by a ``_<n>`` suffix (``hip``, ``hip_1``, ...), order kept."""
    seen: dict[str, int] = {}
    out = []
    for name in names:
        if name in seen:
            seen[name] += 1
            candidate = f"{name}_{seen[name]}"
            while candidate in seen:
                seen[name] += 1
                candidate = f"{name}_{seen[name]}"
            name = candidate
        seen.setdefault(name, 0)
        out.append(name)
    return out


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A joint hierarchy in parents-first order.

    Parameters
    ----------
    names : sequence of str, length J
        Unique joint names (canonical names once mapped).
    parents : array_like of int, shape (J,)
        Parent index of each joint, ``-1`` for a root; ``parents[i] < i``.
    rest_local : array_like, shape (J, 4, 4)
        Rest transform of each joint relative to its parent (meters,
        column vectors). The pose the skeleton takes with no animation.
    bind_world : array_like, shape (J, 4, 4), optional
        World-space joint matrices at bind time, ``M_{i,0}`` of the paper's
        eq. 1. Defaults to the world transforms of the rest pose.
    source_names : sequence of str, optional
        The names the joints had in the file they came from.
    metadata : dict, optional
        Per-skeleton extras (e.g. ``{"rotation_orders": [...]}``).
    """

    names: tuple[str, ...]
    parents: np.ndarray
    rest_local: np.ndarray
    bind_world: np.ndarray = None  # type: ignore[assignment]
    source_names: tuple[str, ...] | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = tuple(str(n) for n in self.names)
        count = len(names)
        if count == 0:
            raise ValidationError("a skeleton needs at least one joint")
        if count > limit("joints"):
            raise ValidationError(f"{count} joints is more than the limit of {limit('joints')} "
                                  f"(set TOOLKIT_MAX_JOINTS to raise it)")
        seen: dict[str, int] = {}
        for i, name in enumerate(names):
            if not name:
                raise ValidationError("joint names must not be empty", where=f"joint {i}")
            if name in seen:
                raise ValidationError(f"duplicate joint name {name!r} (also joint {seen[name]})",
                                      where=f"joint {i}")
            seen[name] = i
        parents = np.asarray(self.parents)
        if parents.shape != (count,) or not np.issubdtype(parents.dtype, np.integer):
            raise ValidationError(f"parents must be {count} integers, got shape {parents.shape} "
                                  f"of {parents.dtype}")
        bad = np.nonzero((parents >= np.arange(count)) | (parents < -1))[0]
        if bad.size:
            i = int(bad[0])
            raise ValidationError(f"parent index {int(parents[i])} is not a joint before it "
                                  f"(parents-first order needs -1 <= parent < {i})",
                                  where=f"joint {i} {names[i]!r}")
        rest = np.asarray(self.rest_local, dtype=np.float64)
        if rest.shape != (count, 4, 4):
            raise ValidationError(f"rest_local must have shape ({count}, 4, 4), got {rest.shape}")
        if not np.all(np.isfinite(rest)):
            i = int(np.flatnonzero(~np.isfinite(rest).all(axis=(1, 2)))[0])
            raise ValidationError("rest_local contains NaN or Inf", where=f"joint {i} {names[i]!r}")
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "parents", frozen_array(parents, np.int32))
        object.__setattr__(self, "rest_local", frozen_array(rest))
        if self.bind_world is None:
            bind = self.rest_world()
            if not np.all(np.isfinite(bind)):
                i = int(np.flatnonzero(~np.isfinite(bind).all(axis=(1, 2)))[0])
                raise ValidationError("the rest pose overflows to Inf in world space (translations or scales "
                                      "far too large)", where=f"joint {i} {names[i]!r}")
        else:
            bind = np.asarray(self.bind_world, dtype=np.float64)
            if bind.shape != (count, 4, 4):
                raise ValidationError(f"bind_world must have shape ({count}, 4, 4), got {bind.shape}")
            if not np.all(np.isfinite(bind)):
                raise ValidationError("bind_world contains NaN or Inf")
        object.__setattr__(self, "bind_world", frozen_array(bind))
        if self.source_names is not None:
            src = tuple(str(n) for n in self.source_names)
            if len(src) != count:
                raise ValidationError(f"source_names has {len(src)} entries for {count} joints")
            object.__setattr__(self, "source_names", src)

    @property
    def joint_count(self) -> int:
        """Number of joints J."""
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of the joint called ``name``; :class:`ValidationError` listing valid names if absent."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ValidationError(f"no joint named {name!r}; joints are {list(self.names)}") from None

    def children(self, joint: int) -> list[int]:
        """Indices of the direct children of ``joint``."""
        return [int(i) for i in np.nonzero(self.parents == joint)[0]]

    def roots(self) -> list[int]:
        """Indices of the joints that have no parent."""
        return [int(i) for i in np.nonzero(self.parents < 0)[0]]

    def depths(self) -> np.ndarray:
        """Depth of each joint (roots 0), shape (J,)."""
        depth = np.zeros(self.joint_count, dtype=np.int32)
        for d, level in enumerate(depth_levels(self.parents)):
            depth[level] = d
        return depth

    def paths(self) -> list[str]:
        """Slash-separated paths from the root, e.g. ``"BODY/hip/abdomen"`` (UsdSkel joint paths)."""
        paths: list[str] = []
        for name, p in zip(self.names, self.parents):
            paths.append(name if p < 0 else paths[p] + "/" + name)
        return paths

    def rest_world(self) -> np.ndarray:
        """World-space rest transforms, shape (J, 4, 4)."""
        return local_to_world(self.parents, self.rest_local)

    def rest_positions(self) -> np.ndarray:
        """World-space rest positions of the joints, shape (J, 3), meters."""
        return self.rest_world()[:, :3, 3]

    def subset_mask(self, names: Sequence[str]) -> np.ndarray:
        """Boolean mask, shape (J,), of the joints whose names are in ``names``."""
        wanted = set(names)
        return np.array([n in wanted for n in self.names], dtype=bool)
