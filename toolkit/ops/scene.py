"""Several figures in one asset: a skeleton with one root hierarchy per figure.

A file may hold several characters (UsdSkel stages with several skeletons, glTF files with
skins over separate hierarchies). The model keeps them in one :class:`~toolkit.model.Asset`
whose skeleton has several roots; each figure's joints, meshes and clips stay as they were.
"""
from __future__ import annotations

import numpy as np

from ..model import Animation, Asset, Skeleton, Skin
from .resample import sample_animation


def _unique(names: list[str], taken: set[str], suffix: str) -> list[str]:
    out = []
    for name in names:
        candidate = name
        while candidate in taken:
            candidate = f"{candidate}{suffix}"
        taken.add(candidate)
        out.append(candidate)
    return out


def merge_figures(figures: list[Asset]) -> Asset:
    """One asset holding every figure: their skeletons side by side (several roots), all meshes, merged clips.

    Joint names that clash get a suffix ``_<figure index>``. Clip ``k`` of the result holds
    clip ``k`` of every figure (a figure without one stays at rest), sampled at the union of
    their sample times (each held outside its own span). Figures without a skeleton contribute
    their meshes only. The first figure's metadata is kept, with every figure's report.
    """
    rigged = [f for f in figures if f.skeleton is not None]
    if len(rigged) <= 1 and len(figures) == 1:
        return figures[0]
    names: list[str] = []
    sources: list[str] = []
    parents, rest, bind = [], [], []
    offsets: list[int] = []
    taken: set[str] = set()
    for k, figure in enumerate(rigged):
        skel = figure.skeleton
        offset = len(names)
        offsets.append(offset)
        names += _unique(list(skel.names), taken, f"_{k}")
        sources += list(skel.source_names or skel.names)
        parents.append(np.where(skel.parents >= 0, skel.parents + offset, -1))
        rest.append(skel.rest_local)
        bind.append(skel.bind_world)
    skeleton = None
    if rigged:
        skeleton = Skeleton(names=names, parents=np.concatenate(parents), rest_local=np.concatenate(rest),
                            bind_world=np.concatenate(bind), source_names=sources)
    meshes, skins = [], []
    for figure in figures:
        offset = offsets[rigged.index(figure)] if figure in rigged else 0
        for mesh, skin in zip(figure.meshes, figure.skins):
            meshes.append(mesh)
            skins.append(None if skin is None else Skin(joint_indices=skin.joint_indices + offset,
                                                        weights=skin.weights, geom_bind=skin.geom_bind,
                                                        method=skin.method))
    clips = []
    for k in range(max((len(f.animations) for f in rigged), default=0)):
        parts = [(f, f.animations[k] if k < len(f.animations) else None) for f in rigged]
        times = np.unique(np.concatenate([c.times for _, c in parts if c is not None]))
        fps = next(c.fps for _, c in parts if c is not None)
        sampled = [sample_animation(c, times) if c is not None else
                   Animation.rest(f.skeleton, fps=fps, times=times) for f, c in parts]
        shape_names: list[str] = []
        shape_columns: list[np.ndarray] = []
        for clip in sampled:
            for name, column in zip(clip.blend_shape_names, clip.blend_shape_weights.T):
                if name not in shape_names:
                    shape_names.append(name)
                    shape_columns.append(column)
        first = next(c for _, c in parts if c is not None)
        clips.append(Animation(name=first.name, fps=fps, times=times,
                               rotations=np.concatenate([c.rotations for c in sampled], axis=1),
                               translations=np.concatenate([c.translations for c in sampled], axis=1),
                               scales=np.concatenate([c.scales for c in sampled], axis=1),
                               blend_shape_names=tuple(shape_names),
                               blend_shape_weights=np.stack(shape_columns, axis=1) if shape_columns else None,
                               metadata=dict(first.metadata)))
    metadata = dict(figures[0].metadata)
    metadata["report"] = [line for f in figures for line in f.metadata.get("report", [])]
    metadata["figures"] = len(rigged)
    return Asset(skeleton=skeleton, meshes=tuple(meshes), skins=tuple(skins), animations=tuple(clips),
                 metadata=metadata)


def figure_roots(asset: Asset) -> list[str]:
    """The root joint of each figure (each root hierarchy of the skeleton), in skeleton order."""
    if asset.skeleton is None:
        return []
    return [asset.skeleton.names[r] for r in asset.skeleton.roots()]


def pick_figure(asset: Asset, figure: str | int) -> Asset:
    """One figure of a multi-figure asset: its joint hierarchy, the meshes it skins, its clips.

    ``figure`` is a root joint's name or a 0-based index into :func:`figure_roots`.
    Unskinned meshes stay with every figure.

    Raises
    ------
    UsageError
        Listing the figures, when there is no such one.
    """
    from ..errors import UsageError

    roots = figure_roots(asset)
    text = str(figure)
    if text in roots:
        k = roots.index(text)
    elif text.isdigit() and int(text) < len(roots):
        k = int(text)
    else:
        listed = ", ".join(f"{i}: {n}" for i, n in enumerate(roots)) or "none"
        raise UsageError(f"--figure {figure!r}: the figures (root joints) are {listed}")
    skel = asset.skeleton
    assert skel is not None
    root = skel.roots()[k]
    top = np.arange(skel.joint_count)
    for j, p in enumerate(skel.parents):
        if p >= 0:
            top[j] = top[p]
    members = np.nonzero(top == root)[0]
    new_index = np.full(skel.joint_count, -1)
    new_index[members] = np.arange(members.size)
    one = Skeleton(names=[skel.names[j] for j in members],
                   parents=[int(new_index[skel.parents[j]]) if skel.parents[j] >= 0 else -1 for j in members],
                   rest_local=skel.rest_local[members], bind_world=skel.bind_world[members],
                   source_names=[skel.source_names[j] for j in members] if skel.source_names else None)
    # A second character's joints were renamed apart (hip_1, ...): alone, it takes its names back, and maps
    # onto canonical names again.
    names = list(one.names)
    others = {n for n in skel.names} - set(names)
    suffix = names[0][names[0].rfind("_"):] if "_" in names[0] else ""
    if suffix and all(n.endswith(suffix) and n[:-len(suffix)] in others for n in names):
        stripped = [n[:-len(suffix)] for n in names]
        one = Skeleton(names=stripped, parents=one.parents, rest_local=one.rest_local, bind_world=one.bind_world,
                       source_names=stripped if one.source_names == names else one.source_names)
    from .mapping import canonicalize_names

    one, _ = canonicalize_names(one)
    meshes, skins = [], []
    for mesh, skin in zip(asset.meshes, asset.skins):
        if skin is None:
            meshes.append(mesh)
            skins.append(None)
            continue
        used = np.unique(skin.joint_indices[skin.weights > 0])
        if used.size and np.all(top[used] == root):
            meshes.append(mesh)
            skins.append(Skin(joint_indices=np.where(skin.weights > 0, new_index[skin.joint_indices], 0),
                              weights=skin.weights, geom_bind=skin.geom_bind, method=skin.method))
    clips = [Animation(name=c.name, fps=c.fps, times=c.times, rotations=c.rotations[:, members],
                       translations=c.translations[:, members], scales=c.scales[:, members],
                       blend_shape_names=c.blend_shape_names, blend_shape_weights=c.blend_shape_weights,
                       metadata=dict(c.metadata)) for c in asset.animations]
    return Asset(skeleton=one, meshes=tuple(meshes), skins=tuple(skins), animations=tuple(clips),
                 metadata={**asset.metadata, "figures": 1, "figure": roots[k]})
