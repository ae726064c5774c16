"""Human rigs in the common namings, built in code for the mapping tests (import as ``from human_rigs import ...``).

Each rig has its own hierarchy (CMU's LHipJoint and Neck1, MocapBank's Chest2 and
LeftShoulder = upper arm, Biped's thighs under Bip01 Spine and clavicles under
Bip01 Neck, Unreal's twist bones, ...), placed on the canonical skeleton's
proportions in the rig's own units, in a T or an A rest pose (arms 45 degrees
down). ``expected`` is what each joint must map onto (None: an extra joint).
"""
from __future__ import annotations

import numpy as np

from toolkit.canonical import canonical_joints
from toolkit.model import Animation, Skeleton
from toolkit.transforms import euler_to_quat

_HEAD = {j.name: np.array(j.head) for j in canonical_joints()}
_TAIL = {j.name: np.array(j.tail) for j in canonical_joints()}
ARM_PARTS = ("Shldr", "ForeArm", "Hand", "Thumb", "Index", "Mid", "Ring", "Pinky")


def _at(spec) -> np.ndarray:
    """A canonical position: ``"lShldr"`` (joint head), ``"^lHand"`` (bone tail) or ``(a, b, t)`` between."""
    if isinstance(spec, tuple):
        a, b, t = spec
        return _at(a) + t * (_at(b) - _at(a))
    return _TAIL[spec[1:]] if spec.startswith("^") else _HEAD[spec]


def _sides(rows, left: str, right: str):
    """Rows with ``{S}`` (side word) and ``{c}`` (canonical side letter) for both sides."""
    def fill(x, S, c):
        if isinstance(x, str):
            return x.format(S=S, c=c)
        if isinstance(x, tuple):
            return tuple(fill(v, S, c) for v in x)
        return x

    return [tuple(fill(x, S, c) for x in row) for S, c in ((left, "l"), (right, "r")) for row in rows]


def _cmu():
    rows = [("Hips", None, "hip", "hip"), ("LowerBack", "Hips", "hip", "abdomen"),
            ("Spine", "LowerBack", ("abdomen", "chest", 0.5), None), ("Spine1", "Spine", "chest", "chest"),
            ("Neck", "Spine1", "chest", "neck"), ("Neck1", "Neck", ("neck", "head", 0.5), None),
            ("Head", "Neck1", "head", "head")]
    rows += _sides([("{S}HipJoint", "Hips", "hip", "{c}Buttock"), ("{S}UpLeg", "{S}HipJoint", "{c}Thigh", "{c}Thigh"),
                    ("{S}Leg", "{S}UpLeg", "{c}Shin", "{c}Shin"), ("{S}Foot", "{S}Leg", "{c}Foot", "{c}Foot"),
                    ("{S}ToeBase", "{S}Foot", "{c}Toe", "{c}Toe"),
                    ("{S}Shoulder", "Spine1", "chest", "{c}Collar"), ("{S}Arm", "{S}Shoulder", "{c}Shldr", "{c}Shldr"),
                    ("{S}ForeArm", "{S}Arm", "{c}ForeArm", "{c}ForeArm"), ("{S}Hand", "{S}ForeArm", "{c}Hand", "{c}Hand"),
                    ("{S}FingerBase", "{S}Hand", "{c}Mid1", "{c}Mid1"), ("{S}HandIndex1", "{S}FingerBase", "{c}Mid2", "{c}Index1")],
                   "Left", "Right")
    # CMU spells the hip joints and thumbs LHipJoint / LThumb.
    rows = [(n.replace("LeftHipJoint", "LHipJoint").replace("RightHipJoint", "RHipJoint"),
             p and p.replace("LeftHipJoint", "LHipJoint").replace("RightHipJoint", "RHipJoint"), w, lab)
            for n, p, w, lab in rows]
    rows += [("LThumb", "LeftHand", "lThumb1", "lThumb1"), ("RThumb", "RightHand", "rThumb1", "rThumb1")]
    return rows


def _mocapbank():
    rows = [("Hips", None, "hip", "hip"), ("Chest", "Hips", "abdomen", "abdomen"), ("Chest2", "Chest", "chest", "chest"),
            ("Neck", "Chest2", "neck", "neck"), ("Head", "Neck", "head", "head")]
    rows += _sides([("{S}Collar", "Chest2", "{c}Collar", "{c}Collar"),
                    ("{S}Shoulder", "{S}Collar", "{c}Shldr", "{c}Shldr"),
                    ("{S}Elbow", "{S}Shoulder", "{c}ForeArm", "{c}ForeArm"),
                    ("{S}Wrist", "{S}Elbow", "{c}Hand", "{c}Hand"),
                    ("{S}Hip", "Hips", "{c}Thigh", "{c}Thigh"), ("{S}Knee", "{S}Hip", "{c}Shin", "{c}Shin"),
                    ("{S}Ankle", "{S}Knee", "{c}Foot", "{c}Foot")], "Left", "Right")
    return rows


def _mixamo():
    m = "mixamorig:"
    rows = [(m + "Hips", None, "hip", "hip"), (m + "Spine", m + "Hips", "abdomen", "abdomen"),
            (m + "Spine1", m + "Spine", ("abdomen", "chest", 0.5), None), (m + "Spine2", m + "Spine1", "chest", "chest"),
            (m + "Neck", m + "Spine2", "neck", "neck"), (m + "Head", m + "Neck", "head", "head"),
            (m + "HeadTop_End", m + "Head", "^head", None)]
    rows += _sides([(m + "{S}UpLeg", m + "Hips", "{c}Thigh", "{c}Thigh"), (m + "{S}Leg", m + "{S}UpLeg", "{c}Shin", "{c}Shin"),
                    (m + "{S}Foot", m + "{S}Leg", "{c}Foot", "{c}Foot"), (m + "{S}ToeBase", m + "{S}Foot", "{c}Toe", "{c}Toe"),
                    (m + "{S}Toe_End", m + "{S}ToeBase", "^{c}Toe", None),
                    (m + "{S}Shoulder", m + "Spine2", "{c}Collar", "{c}Collar"),
                    (m + "{S}Arm", m + "{S}Shoulder", "{c}Shldr", "{c}Shldr"),
                    (m + "{S}ForeArm", m + "{S}Arm", "{c}ForeArm", "{c}ForeArm"),
                    (m + "{S}Hand", m + "{S}ForeArm", "{c}Hand", "{c}Hand"),
                    (m + "{S}HandThumb1", m + "{S}Hand", "{c}Thumb1", "{c}Thumb1"),
                    (m + "{S}HandThumb2", m + "{S}HandThumb1", "{c}Thumb2", "{c}Thumb2"),
                    (m + "{S}HandIndex1", m + "{S}Hand", "{c}Index1", "{c}Index1"),
                    (m + "{S}HandIndex2", m + "{S}HandIndex1", "{c}Index2", "{c}Index2"),
                    (m + "{S}HandMiddle1", m + "{S}Hand", "{c}Mid1", "{c}Mid1"),
                    (m + "{S}HandMiddle2", m + "{S}HandMiddle1", "{c}Mid2", "{c}Mid2")], "Left", "Right")
    return rows


def _biped():
    b = "Bip01 "
    rows = [("Bip01", None, ("hip", "BODY", 0.0), "BODY"), (b + "Pelvis", "Bip01", "hip", "hip"),
            (b + "Spine", b + "Pelvis", "abdomen", "abdomen"), (b + "Spine1", b + "Spine", ("abdomen", "chest", 0.5), None),
            (b + "Spine2", b + "Spine1", "chest", "chest"), (b + "Neck", b + "Spine2", "neck", "neck"),
            (b + "Head", b + "Neck", "head", "head"), (b + "HeadNub", b + "Head", "^head", None)]
    rows += _sides([(b + "{S} Thigh", b + "Spine", "{c}Thigh", "{c}Thigh"), (b + "{S} Calf", b + "{S} Thigh", "{c}Shin", "{c}Shin"),
                    (b + "{S} Foot", b + "{S} Calf", "{c}Foot", "{c}Foot"), (b + "{S} Toe0", b + "{S} Foot", "{c}Toe", "{c}Toe"),
                    (b + "{S} Toe0Nub", b + "{S} Toe0", "^{c}Toe", None),
                    (b + "{S} Clavicle", b + "Neck", "{c}Collar", "{c}Collar"),
                    (b + "{S} UpperArm", b + "{S} Clavicle", "{c}Shldr", "{c}Shldr"),
                    (b + "{S} Forearm", b + "{S} UpperArm", "{c}ForeArm", "{c}ForeArm"),
                    (b + "{S} Hand", b + "{S} Forearm", "{c}Hand", "{c}Hand"),
                    (b + "{S} Finger0", b + "{S} Hand", "{c}Thumb1", "{c}Thumb1"),
                    (b + "{S} Finger01", b + "{S} Finger0", "{c}Thumb2", "{c}Thumb2"),
                    (b + "{S} Finger2", b + "{S} Hand", "{c}Mid1", "{c}Mid1"),
                    (b + "{S} Finger21", b + "{S} Finger2", "{c}Mid2", "{c}Mid2")], "L", "R")
    return rows


def _unreal():
    rows = [("root", None, ("hip", "BODY", 1.0), "BODY"), ("pelvis", "root", "hip", "hip"),
            ("spine_01", "pelvis", "abdomen", "abdomen"), ("spine_02", "spine_01", ("abdomen", "chest", 0.5), None),
            ("spine_03", "spine_02", "chest", "chest"), ("neck_01", "spine_03", "neck", "neck"),
            ("head", "neck_01", "head", "head")]
    rows += _sides([("thigh_{S}", "pelvis", "{c}Thigh", "{c}Thigh"),
                    ("thigh_twist_01_{S}", "thigh_{S}", ("{c}Thigh", "{c}Shin", 0.5), None),
                    ("calf_{S}", "thigh_{S}", "{c}Shin", "{c}Shin"),
                    ("calf_twist_01_{S}", "calf_{S}", ("{c}Shin", "{c}Foot", 0.5), None),
                    ("foot_{S}", "calf_{S}", "{c}Foot", "{c}Foot"), ("ball_{S}", "foot_{S}", "{c}Toe", "{c}Toe"),
                    ("clavicle_{S}", "spine_03", "{c}Collar", "{c}Collar"),
                    ("upperarm_{S}", "clavicle_{S}", "{c}Shldr", "{c}Shldr"),
                    ("upperarm_twist_01_{S}", "upperarm_{S}", ("{c}Shldr", "{c}ForeArm", 0.5), None),
                    ("lowerarm_{S}", "upperarm_{S}", "{c}ForeArm", "{c}ForeArm"),
                    ("lowerarm_twist_01_{S}", "lowerarm_{S}", ("{c}ForeArm", "{c}Hand", 0.5), None),
                    ("hand_{S}", "lowerarm_{S}", "{c}Hand", "{c}Hand"),
                    ("thumb_01_{S}", "hand_{S}", "{c}Thumb1", "{c}Thumb1"),
                    ("index_01_{S}", "hand_{S}", "{c}Index1", "{c}Index1"),
                    ("index_02_{S}", "index_01_{S}", "{c}Index2", "{c}Index2"),
                    ("middle_01_{S}", "hand_{S}", "{c}Mid1", "{c}Mid1")], "l", "r")
    return rows


def _vrm():
    rows = [("Hips", None, "hip", "hip"), ("Spine", "Hips", "abdomen", "abdomen"),
            ("Chest", "Spine", ("abdomen", "chest", 0.5), None), ("UpperChest", "Chest", "chest", "chest"),
            ("Neck", "UpperChest", "neck", "neck"), ("Head", "Neck", "head", "head"),
            ("LeftEye", "Head", "leftEye", "leftEye"), ("RightEye", "Head", "rightEye", "rightEye")]
    rows += _sides([("{S}UpperLeg", "Hips", "{c}Thigh", "{c}Thigh"), ("{S}LowerLeg", "{S}UpperLeg", "{c}Shin", "{c}Shin"),
                    ("{S}Foot", "{S}LowerLeg", "{c}Foot", "{c}Foot"), ("{S}Toes", "{S}Foot", "{c}Toe", "{c}Toe"),
                    ("{S}Shoulder", "UpperChest", "{c}Collar", "{c}Collar"),
                    ("{S}UpperArm", "{S}Shoulder", "{c}Shldr", "{c}Shldr"),
                    ("{S}LowerArm", "{S}UpperArm", "{c}ForeArm", "{c}ForeArm"),
                    ("{S}Hand", "{S}LowerArm", "{c}Hand", "{c}Hand"),
                    ("{S}ThumbProximal", "{S}Hand", "{c}Thumb1", "{c}Thumb1"),
                    ("{S}IndexProximal", "{S}Hand", "{c}Index1", "{c}Index1"),
                    ("{S}IndexIntermediate", "{S}IndexProximal", "{c}Index2", "{c}Index2"),
                    ("{S}MiddleProximal", "{S}Hand", "{c}Mid1", "{c}Mid1")], "Left", "Right")
    return rows


NAMINGS = {"cmu": _cmu, "mocapbank": _mocapbank, "mixamo": _mixamo, "biped": _biped, "unreal": _unreal, "vrm": _vrm}
#: Meters per rig unit: each rig in its own units.
UNITS = {"cmu": 0.056444, "mocapbank": 0.01, "mixamo": 0.01, "biped": 0.0254, "unreal": 0.01, "vrm": 1.0}


def human_rig(naming: str, pose: str = "T", *, units: float | None = None) -> tuple[Skeleton, dict[str, str | None]]:
    """A rig in ``naming`` (a key of :data:`NAMINGS`) with rest ``pose`` ``"T"`` or ``"A"``.

    Returns the skeleton (rest orientations identity, offsets in the rig's
    units) and ``{joint: expected canonical label or None}``.
    """
    rows = NAMINGS[naming]()
    names = [r[0] for r in rows]
    parents = [-1 if r[1] is None else names.index(r[1]) for r in rows]
    world = np.array([_at(r[2]) for r in rows], dtype=float)
    labels = {r[0]: r[3] for r in rows}
    if pose == "A":
        for c, sign in (("l", 1.0), ("r", -1.0)):
            shoulder = next(i for i, r in enumerate(rows) if r[3] == f"{c}Shldr")
            arm = [i for i in range(len(rows)) if _descends(parents, i, shoulder)]
            angle = np.radians(-45.0 * sign)
            rot = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
            world[arm] = (world[arm] - world[shoulder]) @ rot.T + world[shoulder]
    world /= UNITS[naming] if units is None else units
    local = np.tile(np.eye(4), (len(rows), 1, 1))
    for i, p in enumerate(parents):
        local[i, :3, 3] = world[i] - (world[p] if p >= 0 else 0.0)
    return Skeleton(names=names, parents=parents, rest_local=local), labels


def _descends(parents, i, top) -> bool:
    while i >= 0:
        if i == top:
            return True
        i = parents[i]
    return False


def walk_clip(skeleton: Skeleton, labels: dict[str, str | None], *, seconds: float = 2.0, fps: float = 25.0,
              units: float = 1.0) -> Animation:
    """A walk (legs, knees, arms, elbows and spine swinging; the root moving forward at 1.2 m/s and bobbing).

    Rotations are in each joint's own (rest = world) axes, keyed by the canonical label the joint should have.
    """
    times = np.arange(int(round(seconds * fps)) + 1) / fps
    phase = 2 * np.pi * times / 1.1
    s = np.sin(phase)
    deg = {  # label -> (rx, ry, rz) in degrees per frame
        "hip": (3 * np.sin(2 * phase), 6 * s, 2 * s),
        "abdomen": (2 + 0 * s, -3 * s, 0 * s), "chest": (2 + 0 * s, -4 * s, 0 * s),
        "neck": (-2 + 0 * s, 3 * s, 0 * s), "head": (3 * np.sin(2 * phase), 0 * s, 0 * s),
    }
    for c, sign in (("l", 1.0), ("r", -1.0)):
        swing = sign * s
        deg[f"{c}Thigh"] = (-25 * swing, 3 + 0 * s, sign * 4 + 0 * s)
        deg[f"{c}Shin"] = (30 + 30 * np.maximum(0, np.sin(phase * sign + 1.2)), 0 * s, 0 * s)
        deg[f"{c}Foot"] = (-10 * swing, 0 * s, 0 * s)
        deg[f"{c}Collar"] = (0 * s, 5 * swing, sign * 5 + 0 * s)
        deg[f"{c}Shldr"] = (10 * swing, -sign * 30 * swing, sign * -20 + 0 * s)
        deg[f"{c}ForeArm"] = (0 * s, -sign * (25 + 15 * np.maximum(0, swing)), 0 * s)
        deg[f"{c}Hand"] = (10 * swing, 0 * s, 0 * s)
    count = skeleton.joint_count
    angles = np.zeros((times.size, count, 3))
    for i, name in enumerate(skeleton.names):
        label = labels.get(name)
        if label in deg:
            angles[:, i] = np.radians(np.stack(deg[label], axis=-1))
    rotations = euler_to_quat(angles, "ZYX")
    rest_t = skeleton.rest_local[:, :3, 3]
    translations = np.broadcast_to(rest_t, (times.size, count, 3)).copy()
    root = skeleton.roots()[0]
    translations[:, root, 2] += 1.2 * times / units
    translations[:, root, 1] += 0.02 * np.cos(2 * phase) / units
    return Animation(name="walk", fps=fps, times=times, rotations=rotations, translations=translations)


def bone_directions(world: np.ndarray, pairs: list[tuple[int, int]]) -> np.ndarray:
    """Unit directions from joint a to joint b for each pair, shape (F, P, 3), from world transforms (F, J, 4, 4)."""
    d = np.stack([world[:, b, :3, 3] - world[:, a, :3, 3] for a, b in pairs], axis=1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)
