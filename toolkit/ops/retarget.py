"""Retarget a clip from one skeleton onto another (usually the canonical one) by bone directions.

1. Joints: the source skeleton is mapped onto the canonical one from its
   topology and rest geometry, names as evidence
   (:func:`toolkit.ops.mapping.map_skeleton`; ``mapping=`` overrides it).
2. Rest-pose correction: for each mapped joint, ``C`` is the smallest rotation
   taking the target's rest bone direction (joint to its mapped child; else,
   when both joints have a single child and neither is mapped, to that
   child) onto the source's. The target joint's world rotation at frame f is
   ``ΔW(f) @ C``, where ``ΔW(f) = W_src(f) @ W_src_rest^-1`` is the source
   joint's world rotation relative to its rest: so bone *directions* carry
   over (an A-pose source drives a T-pose target correctly), and twist about
   the bone comes along with ``ΔW``.
3. Target joints with no source keep their rest rotation relative to their
   parent ("synthesized"); local rotations follow from the world ones.
4. Root translation: the source pelvis's displacement from its rest, scaled
   by the ratio of leg lengths (pelvis height above the ankles), added to the
   target pelvis.
"""
from __future__ import annotations

from os import PathLike

from dataclasses import dataclass, replace

import numpy as np

from ..canonical import PELVIS_JOINT
from ..errors import UsageError, ValidationError
from ..model import Animation, Asset, Skeleton
from ..transforms import (decompose_trs, rotation_between, matrix_to_quat, make_sign_continuous, quat_multiply,
                          quat_to_matrix)
from .arrays import median, percentile
from .compensate import clip_has_root_height
from .fk import forward_kinematics, local_matrices
from .mapping import JointMapping, check_mapping, map_skeleton, restrict, with_source_names
from .resample import resample


@dataclass(frozen=True)
class RetargetReport:
    """Which joints matched. ``mapping`` is source name -> target name."""

    scheme: str
    mapping: dict[str, str]
    unmatched_source: tuple[str, ...]
    synthesized: tuple[str, ...]
    translation_scale: float
    #: Warnings of the joint mapping (contradicting names, unmapped limb chains).
    warnings: tuple[str, ...] = ()

    def as_dict(self) -> dict:
        return {"scheme": self.scheme, "matched": len(self.mapping), "mapping": dict(self.mapping),
                "unmatched_source": list(self.unmatched_source), "synthesized": list(self.synthesized),
                "translation_scale": round(self.translation_scale, 6), "warnings": list(self.warnings)}


def _leg_length(skeleton: Skeleton, names: dict[str, int]) -> float | None:
    pos = skeleton.rest_positions()
    feet = [names[f] for f in ("lFoot", "rFoot") if f in names]
    if PELVIS_JOINT not in names or not feet:
        return None
    length = float(pos[names[PELVIS_JOINT], 1] - pos[feet, 1].mean())
    return length if length > 1e-9 else None


def _to_root(skeleton: Skeleton, joint: int) -> list[int]:
    """``joint``, its parent, the parent's parent, ... up to the root."""
    chain = [joint]
    while skeleton.parents[chain[-1]] >= 0:
        chain.append(int(skeleton.parents[chain[-1]]))
    return chain


def _leg_chain(skeleton: Skeleton, names: dict[str, int]) -> float | None:
    """Mean thigh-to-ankle length along the bones (thigh to knee plus knee to ankle), of the legs mapped."""
    pos = skeleton.rest_positions()
    sides = [(names[f"{c}Thigh"], names[f"{c}Shin"], names[f"{c}Foot"]) for c in "lr"
             if all(f"{c}{part}" in names for part in ("Thigh", "Shin", "Foot"))]
    if not sides:
        return None
    length = float(np.mean([np.linalg.norm(pos[k] - pos[t]) + np.linalg.norm(pos[a] - pos[k]) for t, k, a in sides]))
    return length if length > 1e-9 else None


def retarget(source: Skeleton, clip: Animation, target: Skeleton, *,
             mapping: dict[str, str] | None = None,
             root_from_rest: bool | None = None) -> tuple[Animation, RetargetReport]:
    """``clip`` (on ``source``) as a clip on ``target``, at the same times.

    Parameters
    ----------
    source : Skeleton
    clip : Animation
        On ``source``'s joints.
    target : Skeleton
        Usually canonical (or a figure mapped onto it).
    mapping : dict, optional
        Source name -> target name; default: :func:`~toolkit.ops.mapping.map_skeleton`
        of ``source``, limited to the joints ``target`` has.
    root_from_rest : bool, optional
        ``True``: the source's rest pose stands on the clip's floor, so the pelvis's
        displacement from it carries over (scaled by leg length) whatever the motion;
        ``False``: the path from where the clip starts and the height above the
        source's ground; default: ``True`` when the clip's median pelvis height is
        within a quarter leg of the rest's.

    Returns
    -------
    (Animation, RetargetReport)

    Example
    -------
    A clip on the canonical skeleton, put on a Poser figure of other proportions:

    >>> import toolkit
    >>> from toolkit.canonical import canonical_skeleton
    >>> from toolkit.creation import wave_motion
    >>> figure = toolkit.read("fixtures/poser/Runtime/Libraries/Character/toolkit/humanoid.cr2")
    >>> clip, report = retarget(canonical_skeleton(), wave_motion(seconds=1.0), figure.skeleton)
    >>> clip.joint_count == figure.skeleton.joint_count
    True
    """
    warnings: tuple[str, ...] = ()
    if mapping is None:
        match = map_skeleton(source)
        scheme = match.scheme
        mapping = restrict(match, target.names)
        warnings = tuple(match.warnings)
    else:
        scheme = "explicit"
    bad = [f"{s!r}" for s in mapping if s not in source.names] + [
        f"{t!r}" for t in mapping.values() if t not in target.names]
    if bad:
        raise ValidationError(f"the joint mapping names joints the skeletons do not have: {', '.join(bad[:5])}")
    if not mapping:
        raise ValidationError("no source joint maps onto the target skeleton")
    src_index = {n: i for i, n in enumerate(source.names)}
    tgt_index = {n: i for i, n in enumerate(target.names)}
    to_source = {t: src_index[s] for s, t in mapping.items()}
    mapped_sources = set(to_source.values())
    frames = clip.frame_count
    src_rest_world = source.rest_world()
    src_world = forward_kinematics(source, clip)
    tgt_rest_world = target.rest_world()
    tgt_rest_pos = tgt_rest_world[:, :3, 3]
    src_rest_pos = src_rest_world[:, :3, 3]
    # World rotations of the target, joint by joint, parents first.
    world_rot = np.empty((frames, target.joint_count, 3, 3))
    _, rest_r, _ = decompose_trs(target.rest_local)
    rest_local_rot = quat_to_matrix(rest_r)
    synthesized = []
    # A joint above the pelvis (BODY) has no bone to aim: its "bone" to the pelvis is an offset that
    # points up from a root on the floor and down from one at the chest (PHF's BODY), so aiming it
    # would turn the whole figure over.
    above_pelvis = set(_to_root(target, tgt_index[PELVIS_JOINT])[1:]) if PELVIS_JOINT in tgt_index else set()
    for j, name in enumerate(target.names):
        p = target.parents[j]
        if name in to_source:
            s = to_source[name]
            delta = src_world[:, s, :3, :3] @ np.swapaxes(src_rest_world[s, :3, :3], -1, -2)
            correction = np.eye(3)
            child = None if j in above_pelvis else next((k for k in target.children(j) if target.names[k] in to_source
                          and np.linalg.norm(tgt_rest_pos[k] - tgt_rest_pos[j]) > 1e-9
                          and np.linalg.norm(src_rest_pos[to_source[target.names[k]]] - src_rest_pos[s]) > 1e-9),
                         None)
            if child is not None:
                d_tgt = tgt_rest_pos[child] - tgt_rest_pos[j]
                d_src = src_rest_pos[to_source[target.names[child]]] - src_rest_pos[s]
                correction = rotation_between(d_tgt, d_src)
            elif j not in above_pelvis:
                # No mapped child to aim by: a joint with one bone on both sides, neither end mapped
                # (a foot whose toe the mapping left open) aims that bone; without this the foot
                # turns by the source's rotation from ITS rest, toes up where the source's toes
                # went from straight down (a "straight line" rest pose) to forward.
                src_kids, tgt_kids = source.children(s), target.children(j)
                if len(src_kids) == 1 and len(tgt_kids) == 1 and src_kids[0] not in mapped_sources \
                        and target.names[tgt_kids[0]] not in to_source:
                    d_tgt = tgt_rest_pos[tgt_kids[0]] - tgt_rest_pos[j]
                    d_src = src_rest_pos[src_kids[0]] - src_rest_pos[s]
                    if np.linalg.norm(d_tgt) > 1e-9 and np.linalg.norm(d_src) > 1e-9:
                        correction = rotation_between(d_tgt, d_src)
            world_rot[:, j] = delta @ correction @ tgt_rest_world[j, :3, :3]
        else:
            synthesized.append(name)
            parent_rot = world_rot[:, p] if p >= 0 else np.eye(3)[None]
            world_rot[:, j] = parent_rot @ rest_local_rot[j]
    local_rot = world_rot.copy()
    for j in range(target.joint_count):
        p = target.parents[j]
        if p >= 0:
            local_rot[:, j] = np.swapaxes(world_rot[:, p], -1, -2) @ world_rot[:, j]
    rotations = make_sign_continuous(matrix_to_quat(local_rot), axis=0)
    rest_t, _, rest_s = decompose_trs(target.rest_local)
    translations = np.broadcast_to(rest_t, (frames, target.joint_count, 3)).copy()
    scale = 1.0
    src_names = {t: s for s, t in mapping.items()}
    if PELVIS_JOINT in to_source:
        s = to_source[PELVIS_JOINT]
        src_feet = [to_source[f] for f in ("lFoot", "rFoot") if f in to_source]
        src_legs = _leg_length(source, {t: src_index[src_names[t]] for t in src_names})
        tgt_legs = _leg_length(target, tgt_index)
        if src_legs and tgt_legs:
            scale = tgt_legs / src_legs
        if source.metadata.get("rest_from_frame") is not None:
            # A rest taken from the clip (stand_up) may bend its knees or lift a foot: the ratio of
            # thigh-to-ankle bone lengths, which no pose changes.
            src_chain = _leg_chain(source, {t: src_index[src_names[t]] for t in src_names})
            tgt_chain = _leg_chain(target, tgt_index)
            if src_chain and tgt_chain:
                scale = tgt_chain / src_chain
        pelvis = tgt_index[PELVIS_JOINT]
        root = src_world[:, s, :3, 3]
        position = np.empty((frames, 3))
        standing = src_legs is not None and src_legs > 0 and abs(median(root[:, 1]) - src_rest_pos[s, 1]) < 0.25 * src_legs
        if root_from_rest is not None:
            standing = root_from_rest
        if standing or not (src_feet and src_legs and tgt_legs):
            # The source's rest pose stands where the clip does: displacements from it carry over.
            position[:] = tgt_rest_pos[pelvis] + scale * (root - src_rest_pos[s])
        else:
            # A rest pose away from the motion (BVH roots at the origin): the path from where the clip
            # starts, and the height above the source's ground, a low percentile of the lower ankle
            # (robust to a stray first frame), both scaled by leg length.
            floor = percentile(src_world[:, src_feet, 1, 3].min(axis=1), 10)
            tgt_ankle = tgt_rest_pos[[tgt_index[f] for f in ("lFoot", "rFoot") if f in tgt_index], 1].mean()
            position[:, [0, 2]] = tgt_rest_pos[pelvis, [0, 2]] + scale * (root[:, [0, 2]] - root[0, [0, 2]])
            position[:, 1] = tgt_ankle + scale * (root[:, 1] - floor)
        parent = target.parents[pelvis]
        if parent >= 0:
            # World position into the pelvis parent's frame as it turns (a mapped root, BODY, turns
            # with the source's root joint; its translations stay at rest).
            chain = _to_root(target, parent)
            origin = np.broadcast_to(tgt_rest_pos[chain[-1]], (frames, 3))
            for a, b in zip(chain[::-1], chain[-2::-1]):
                origin = origin + np.einsum("fab,b->fa", world_rot[:, a], rest_t[b])
            position = np.einsum("fba,fb->fa", world_rot[:, parent], position - origin)
        translations[:, pelvis] = position
    animation = Animation(name=clip.name, fps=clip.fps, times=clip.times, rotations=rotations,
                          translations=translations, scales=np.broadcast_to(rest_s, (frames, target.joint_count, 3)),
                          metadata={"retargeted_from": clip.name})
    unmatched = tuple(n for n in source.names if n not in mapping)
    return animation, RetargetReport(scheme=scheme, mapping=dict(mapping), unmatched_source=unmatched,
                                     synthesized=tuple(synthesized), translation_scale=scale,
                                     warnings=warnings)


def motion_clip(source: Asset, clip: str | None = None, *, path: str | PathLike[str] | None = None
                ) -> tuple[Skeleton, Animation]:
    """The rig (with the joint names of its file) and one clip of an asset read as a motion source.

    ``clip`` is a clip name or a 0-based index; default the first clip.
    """
    if source.skeleton is None:
        raise UsageError("the motion file has no skeleton to take a clip from", path=path)
    if not source.animations:
        raise UsageError("the motion file has no animation clip", path=path)
    return with_source_names(source.skeleton), source.animations[source.clip_index(clip, path=path)]


#: Rotations (world, column vectors) that stand a rig up along +Y from the axis it stands along, most
#: common first: Z-up files (3ds Max / Biped exports, some BVH writers) before the rarer ones.
UPRIGHT_TURNS: dict[str, np.ndarray] = {
    "+Z": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),
    "-Z": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),
    "+X": np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]),
    "-X": np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]]),
    "-Y": np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]]),
}


def turn_rig(skeleton: Skeleton, clip: Animation, turn: np.ndarray) -> tuple[Skeleton, Animation]:
    """``skeleton`` and ``clip`` with the world turned by the 3x3 rotation ``turn`` (about the origin).

    Only the roots' local transforms change (rest and every frame): the motion is the same,
    seen in turned axes.
    """
    roots = np.flatnonzero(np.asarray(skeleton.parents) < 0)
    lift = np.eye(4)
    lift[:3, :3] = turn
    rest = skeleton.rest_local.copy()
    rest[roots] = lift @ rest[roots]
    metadata = dict(skeleton.metadata)
    if metadata.get("tails") is not None:  # world bone ends
        metadata["tails"] = np.asarray(metadata["tails"]) @ turn.T
    bind = None if skeleton.bind_world is None else lift @ skeleton.bind_world
    turned = Skeleton(names=skeleton.names, parents=skeleton.parents, rest_local=rest, bind_world=bind,
                      source_names=skeleton.source_names, metadata=metadata)
    rotations = clip.rotations.copy()
    rotations[:, roots] = quat_multiply(matrix_to_quat(turn), rotations[:, roots])
    translations = clip.translations.copy()
    translations[:, roots] = translations[:, roots] @ turn.T
    return turned, replace(clip, rotations=rotations, translations=translations)


def pose_as_rest(skeleton: Skeleton, clip: Animation, frame: int) -> Skeleton:
    """``skeleton`` with frame ``frame`` of ``clip`` as its rest pose (local transforms, file units).

    Stored world bone ends (``metadata["tails"]``) and the bind pose move with their joints, and
    ``metadata["rest_from_frame"]`` records the frame. The clip's own transforms are absolute, so
    it plays the same on the re-rested skeleton.
    """
    local = local_matrices(clip)[frame]
    posed = Skeleton(names=skeleton.names, parents=skeleton.parents, rest_local=local)
    moves = posed.rest_world() @ np.linalg.inv(skeleton.rest_world())  # old rest world -> new, per joint
    metadata = dict(skeleton.metadata)
    if metadata.get("tails") is not None:  # world bone ends
        tails = np.asarray(metadata["tails"], dtype=float)
        metadata["tails"] = np.einsum("jab,jb->ja", moves[:, :3, :3], tails) + moves[:, :3, 3]
    metadata["rest_from_frame"] = int(frame)
    bind = None if skeleton.bind_world is None else moves @ skeleton.bind_world
    return Skeleton(names=skeleton.names, parents=skeleton.parents, rest_local=local, bind_world=bind,
                    source_names=skeleton.source_names, metadata=metadata)


#: Where in a clip :func:`stand_up` looks for a pose standing as a human, as fractions of its length.
POSE_SAMPLES = (0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875)


def stand_up(skeleton: Skeleton, clip: Animation, overrides: dict[str, str | None] | None = None
             ) -> tuple[Skeleton, Animation, JointMapping, str | None]:
    """The rig standing +Y up, and its joint mapping: a rig the mapping does not see as a standing
    human (a Z-up file read as it is, as Blender's importer does by default) is tried turned from
    each other axis, and kept turned when it then stands as one, unless its motion already stands
    +Y up (a rest pose lying down that every frame's root rotation stands up: the rig is kept as
    it is, with the turned rig's mapping). Returns the up axis turned from (``None`` when the rig
    is not turned).

    A rest pose that is no human shape at all, every bone along its joint's local X (LaFAN1's and
    Bandai-Namco's files: at zero rotations the legs, spine and arms lie on one line), is replaced
    by a frame of the clip (:data:`POSE_SAMPLES`) that stands +Y up as a human
    (:func:`pose_as_rest`): the mapping then sees the body. Of the frames, the one whose mapping
    has the fewest warnings, the straightest legs on ties; without a warning it is kept before any
    turn is tried (such a line can pass for a human turned from another axis, with limbs swapped
    for the spine). Otherwise a turn without warnings wins; else, when names alone map every limb
    (a running stride, a foot behind its knee, turns the facing the mapping reads), the names map
    the joints on the straightest pose; else the candidate with fewer warnings.
    """
    found = map_skeleton(skeleton, overrides)
    if found.structural:
        return skeleton, clip, found, None
    frames = clip.rotations.shape[0]
    poses = [pose_as_rest(skeleton, clip, f)
             for f in dict.fromkeys(min(int(f * frames), frames - 1) for f in POSE_SAMPLES)]

    def legs(posed: Skeleton, mapping: JointMapping) -> float:
        """Pelvis height above the ankles in ``posed`` (the straighter the stance, the longer)."""
        return _leg_length(posed, {t: posed.names.index(s) for s, t in mapping.mapping.items()}) or 0.0

    tried = [(posed, map_skeleton(posed, overrides)) for posed in poses]
    standing = [(len(m.warnings), -legs(p, m), k) for k, (p, m) in enumerate(tried) if m.structural]
    best_posed = tried[min(standing)[2]] if standing else None
    if best_posed is not None and not best_posed[1].warnings:
        return best_posed[0], clip, best_posed[1], None
    turned_up = _turned_upright(skeleton, clip, overrides)
    if turned_up is not None and not turned_up[2].warnings:
        return turned_up
    if best_posed is not None and not found.unmapped_chains:
        # A pose in motion (a running stride: a foot behind its knee turns the facing) can
        # contradict names that map every limb: the names, on the straightest pose.
        return max(poses, key=lambda p: legs(p, found)), clip, found, None
    if best_posed is not None and (turned_up is None or len(best_posed[1].warnings) <= len(turned_up[2].warnings)):
        return best_posed[0], clip, best_posed[1], None
    return turned_up if turned_up is not None else (skeleton, clip, found, None)


def _turned_upright(skeleton: Skeleton, clip: Animation, overrides: dict[str, str | None] | None
                    ) -> tuple[Skeleton, Animation, JointMapping, str | None] | None:
    """:func:`stand_up`'s turns: the first axis the rig stands along as a human, or ``None``."""
    for axis, turn in UPRIGHT_TURNS.items():
        turned, moved = turn_rig(skeleton, clip, turn)
        upright = map_skeleton(turned, overrides)
        if not upright.structural:
            continue
        index = {t: skeleton.names.index(s) for s, t in upright.mapping.items()}
        feet = [index[f] for f in ("lFoot", "rFoot") if f in index]
        if "head" in index and feet:
            world = forward_kinematics(skeleton, clip)[:, :, :3, 3]
            rise = world[:, index["head"]] - world[:, feet].mean(axis=1)  # feet to head, every frame
            standing = rise[:, 1] > 0.7 * np.linalg.norm(rise, axis=1)
            if np.mean(standing) > 0.5:
                return skeleton, clip, upright, None
        return turned, moved, upright, axis
    return None


def retarget_motion(source: Asset, target: Skeleton, *, fps: float, clip: str | None = None,
                    overrides: dict[str, str | None] | None = None, strict: bool = False,
                    path: str | PathLike[str] | None = None) -> tuple[Animation, dict, bool]:
    """One clip of a rig read from a file, retargeted onto ``target`` and resampled to ``fps``.

    The joints are mapped by :func:`~toolkit.ops.mapping.map_skeleton` (``overrides``
    over it; under ``strict`` its warnings are an error), on the rig stood +Y up first
    (:func:`stand_up`: a Z-up file drives the figure upright; the report's ``up_axis``).
    Returns the clip, a report (``{"mapping": ..., "retarget": ...}``) and whether the
    clip has a root height of its own (for :func:`~toolkit.ops.compensate.compensate`).
    """
    rig, chosen = motion_clip(source, clip, path=path)
    rig, chosen, found, turned_from = stand_up(rig, chosen, overrides)
    check_mapping(found, strict=strict, where=None if path is None else str(path))
    # A rest taken from the clip (stand_up) stands wherever that frame was: the pelvis height is
    # measured above the clip's own ground instead.
    posed = rig.metadata.get("rest_from_frame") is not None
    baked, report = retarget(rig, chosen, target, mapping=restrict(found, target.names),
                             root_from_rest=False if posed else None)
    baked = resample(baked, fps)
    summary = {"mapping": {"scheme": found.scheme, "structural": found.structural, "warnings": found.warnings,
                           "unmapped_chains": list(found.unmapped_chains), "up_axis": turned_from or "+Y",
                           "rest_from_frame": rig.metadata.get("rest_from_frame")},
               "retarget": {**report.as_dict(), "warnings": list(found.warnings)}}
    return replace(baked, name=chosen.name), summary, clip_has_root_height(rig, chosen)
