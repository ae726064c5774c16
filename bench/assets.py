"""Benchmark assets made with the toolkit's own generator (``toolkit.creation``), cached under ``out/bench``.

``figure(folder)``: the humanoid at 49,962 vertices (56 joints, 3 influences, written with 4 glTF slots),
250 frames of the wave at 25 fps, as ``figure50k.usda`` and ``figure50k.glb``.
``cloud(folder, vertices, frames)``: a point cloud over the humanoid with exactly ``vertices`` vertices and
4 influences each (as in ``bench/skinning.py``), ``frames`` frames of the wave, as ``.usdc``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

FIGURE_RESOLUTION = dict(rings=40, sides=48, small_rings=12, small_sides=12)   # 49,962 vertices
FRAMES = 250
FPS = 25.0


def _wave(frames: int):
    from toolkit.creation import wave_motion
    from toolkit.ops.resample import sample_animation

    seconds = (frames - 1) / FPS
    return sample_animation(wave_motion(seconds=max(seconds, 1.0)), np.arange(frames) / FPS)


def figure_asset(frames: int = FRAMES):
    from toolkit.creation import humanoid
    from toolkit.model import Asset

    body = humanoid(**FIGURE_RESOLUTION)
    return Asset(skeleton=body.skeleton, meshes=body.meshes, skins=body.skins, animations=(_wave(frames),),
                 metadata={"name": "Figure"})


def figure(folder: Path) -> dict[str, Path]:
    """``{"usda": ..., "glb": ...}``: the 50k-vertex, 250-frame figure, written once."""
    from toolkit import io

    folder.mkdir(parents=True, exist_ok=True)
    paths = {ext: folder / f"figure50k.{ext}" for ext in ("usda", "glb")}
    if not all(p.is_file() for p in paths.values()):
        asset = figure_asset()
        for p in paths.values():
            io.write(asset, p)
    return paths


def cloud_asset(vertices: int, frames: int):
    """A point cloud of ``vertices`` points over the humanoid, 4 influences each, ``frames`` frames."""
    from toolkit.creation import humanoid
    from toolkit.model import Asset, Mesh, Skin

    body = humanoid()
    rng = np.random.default_rng(0)
    base = body.meshes[0]
    pick = rng.integers(0, base.vertex_count, vertices)
    points = base.points[pick] + rng.normal(scale=0.002, size=(vertices, 3))
    joints = body.skeleton.joint_count
    idx = np.argsort(rng.random((vertices, joints)), axis=1)[:, :4]
    idx[:, 0] = body.skins[0].joint_indices[pick, 0]
    idx[:, 1:] = np.where(idx[:, 1:] == idx[:, :1], (idx[:, 1:] + 1) % joints, idx[:, 1:])
    w = rng.random((vertices, 4)) ** 2
    w[:, 0] += 2.0
    w /= w.sum(axis=1, keepdims=True)
    n = vertices - vertices % 3
    faces = np.arange(n).reshape(-1, 3)
    mesh = Mesh(name="cloud", points=points, faces=faces)
    skin = Skin(joint_indices=idx, weights=-np.sort(-w, axis=1))
    return Asset(skeleton=body.skeleton, meshes=(mesh,), skins=(skin,), animations=(_wave(frames),),
                 metadata={"name": "Cloud"})


def cloud(folder: Path, vertices: int, frames: int) -> Path:
    from toolkit import io

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"cloud{vertices // 1000}k_{frames}f.usdc"
    if not path.is_file():
        io.write(cloud_asset(vertices, frames), path)
    return path
