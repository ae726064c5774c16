"""Re-pose a figure's rest pose onto the canonical T-pose (arms straight out along ±X)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..canonical import canonical_skeleton
from ..errors import ValidationError
from ..model import Asset, Mesh, Skeleton, Skin
from ..transforms import rotation_between
from .lbs import weight_matrix

#: The joints whose bones are turned onto the canonical directions (the arm chains; children follow).
REPOSED_PARTS = ("Shldr", "ForeArm", "Hand")


def repose_to_t_pose(asset: Asset) -> tuple[Asset, list[str]]:
    """The asset with its rest (and bind) pose turned into the canonical T-pose.

    Each arm joint (``lShldr``, ``lForeArm``, ``lHand`` and the right ones) is
    rotated, in world space about its own joint, by the smallest rotation that
    takes its bone (to its canonical child) onto the canonical skeleton's
    direction; descendants follow. The mesh is moved there by LBS with the
    figure's own weights, and the result is bound in that pose. Animations are
    dropped (they were authored against the old rest pose).

    Returns
    -------
    (Asset, list of str)
        The re-posed asset and one report line per joint turned, with the angle.
    """
    skel = asset.skeleton
    if skel is None:
        raise ValidationError("re-posing needs a skeleton")
    canonical = canonical_skeleton()
    canon_pos = canonical.rest_positions()
    pos = skel.rest_positions()
    joints = skel.joint_count
    world_rot = np.tile(np.eye(3), (joints, 1, 1))
    new_pos = pos.copy()
    report = []
    for j, name in enumerate(skel.names):
        p = skel.parents[j]
        if p >= 0:
            world_rot[j] = world_rot[p]
            new_pos[j] = new_pos[p] + world_rot[p] @ (pos[j] - pos[p])
        if not (len(name) > 1 and name[0] in "lr" and name[1:] in REPOSED_PARTS and name in canonical.names):
            continue
        c_index = canonical.index(name)
        kids = [k for k in canonical.children(c_index) if canonical.names[k] in skel.names]
        if not kids:
            continue
        child = skel.index(canonical.names[kids[0]])
        current = world_rot[j] @ (pos[child] - pos[j])
        wanted = canon_pos[kids[0]] - canon_pos[c_index]
        if np.linalg.norm(current) < 1e-9:
            continue
        turn = rotation_between(current, wanted)
        angle = np.degrees(np.arccos(np.clip((np.trace(turn) - 1) / 2, -1, 1)))
        world_rot[j] = turn @ world_rot[j]
        if angle > 1e-6:
            report.append(f"rest pose: turned {name} by {angle:.1f} degrees onto the T-pose")
    # Per-joint world transforms taking the old rest to the new one.
    moves = np.tile(np.eye(4), (joints, 1, 1))
    moves[:, :3, :3] = world_rot
    moves[:, :3, 3] = new_pos - np.einsum("jab,jb->ja", world_rot, pos)
    meshes: list[Mesh] = []
    skins: list[Skin | None] = []
    for mesh, skin in zip(asset.meshes, asset.skins):
        if skin is None:
            meshes.append(mesh)
            skins.append(None)
            continue
        meshes.append(_move_mesh(mesh, skin, moves, joints))
        skins.append(Skin(joint_indices=skin.joint_indices, weights=skin.weights, method=skin.method))
    local = np.tile(np.eye(4), (joints, 1, 1))
    for j, p in enumerate(skel.parents):
        local[j, :3, 3] = new_pos[j] - (new_pos[p] if p >= 0 else 0.0)
    metadata = dict(skel.metadata)
    if "tails" in metadata:
        tails = np.asarray(metadata["tails"])
        metadata["tails"] = new_pos + np.einsum("jab,jb->ja", world_rot, tails - pos)
    reposed = Skeleton(names=skel.names, parents=skel.parents, rest_local=local, source_names=skel.source_names,
                       metadata=metadata)
    out = Asset(skeleton=reposed, meshes=tuple(meshes), skins=tuple(skins), animations=(),
                metadata={**asset.metadata, "report": list(asset.metadata.get("report", [])) + report})
    return out, report


def _move_mesh(mesh: Mesh, skin: Skin, moves: np.ndarray, joints: int) -> Mesh:
    bound = mesh.points @ skin.geom_bind[:3, :3].T + skin.geom_bind[:3, 3]
    w = weight_matrix(skin, joints)
    blended = (w @ moves[:, :3, :].reshape(joints, 12)).reshape(-1, 3, 4)
    points = np.einsum("vij,vj->vi", blended[:, :, :3], bound) + blended[:, :, 3]
    normals = None
    if mesh.normals is not None:
        n = np.einsum("vij,vj->vi", blended[:, :, :3], mesh.normals @ np.linalg.inv(skin.geom_bind[:3, :3]).T)
        normals = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-20)
    shapes = []
    for shape in mesh.blend_shapes:  # offsets turn with their vertices' blended transforms
        rows = shape.vertex_indices(mesh.vertex_count)
        linear = blended[rows, :, :3] @ skin.geom_bind[:3, :3]

        def carry(offsets, linear=linear):
            return None if offsets is None else np.einsum("vij,vj->vi", linear, offsets)

        shapes.append(replace(shape, offsets=carry(shape.offsets), normal_offsets=carry(shape.normal_offsets),
                              inbetweens=tuple(replace(b, offsets=carry(b.offsets),
                                                       normal_offsets=carry(b.normal_offsets))
                                               for b in shape.inbetweens)))
    return Mesh(name=mesh.name, points=points, faces=mesh.faces, normals=normals, uvs=mesh.uvs,
                face_groups=mesh.face_groups, group_names=mesh.group_names, face_materials=mesh.face_materials,
                materials=mesh.materials, source_vertex=mesh.source_vertex, blend_shapes=tuple(shapes),
                metadata=dict(mesh.metadata))
