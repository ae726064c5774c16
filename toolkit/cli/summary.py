"""Plain-data summaries of an asset, shared by ``info`` and ``convert``."""
from __future__ import annotations

import numpy as np

from ..canonical import match_joint_names
from ..model import Asset


def asset_summary(asset: Asset) -> dict:
    """Counts, canonical mapping and influence statistics, JSON-ready."""
    skel = asset.skeleton
    out: dict = {"joints": 0 if skel is None else skel.joint_count, "meshes": [], "animations": []}
    if skel is not None:
        match = match_joint_names(skel.names)
        out["canonical"] = {"scheme": match.scheme, "mapped": len(match.mapping),
                            "missing": list(match.missing), "extra": list(match.unmatched)}
        out["root"] = [skel.names[i] for i in skel.roots()]
    for mesh, skin in zip(asset.meshes, asset.skins):
        entry = {"name": mesh.name, "vertices": mesh.vertex_count, "faces": mesh.face_count,
                 "groups": len(mesh.group_names), "materials": len(mesh.materials),
                 "normals": mesh.normals is not None, "uvs": mesh.uvs is not None, "skinned": skin is not None}
        if skin is not None:
            counts = np.count_nonzero(skin.weights, axis=1)
            sums = skin.weights.sum(axis=1)
            entry["influences"] = {"max": int(counts.max(initial=0)), "mean": round(float(counts.mean()), 3),
                                   "max_weight_sum_error": float(np.abs(sums - 1).max(initial=0))}
        out["meshes"].append(entry)
    for clip in asset.animations:
        out["animations"].append({"name": clip.name, "frames": clip.frame_count, "fps": clip.fps,
                                  "duration": round(clip.duration, 6)})
    out["report"] = list(asset.metadata.get("report", []))
    return out
