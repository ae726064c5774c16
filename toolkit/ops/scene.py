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
