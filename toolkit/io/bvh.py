"""BioVision Hierarchy (``.bvh``) motion: reader and writer.

Border conversions: a joint's ``CHANNELS`` order is its rotation order as
written, ``Zrotation Xrotation Yrotation`` meaning ``R = Rz @ Rx @ Ry`` (our
order string ``"ZXY"``); angles are degrees in the file, radians inside;
positions are multiplied by ``scale`` (BVH files carry no unit: CMU files are
in inches/scaled units, others in centimeters; default 1, so retargeting
scales the root motion by leg length). Position channels give the joint's
local translation directly (as Blender's importer reads them). ``End Site``
offsets become the bone tails of their joints.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ReadError, UsageError
from ..limits import check_limit, limit
from ..ops.mapping import canonicalize_names
from ..model import Animation, Asset, Skeleton, local_to_world
from ..transforms import decompose_trs, euler_to_quat, matrix_to_euler, quat_to_matrix
from . import register_format
from ._atomic import write_files_atomically

_POSITIONS = ("Xposition", "Yposition", "Zposition")
_ROTATIONS = ("Xrotation", "Yrotation", "Zrotation")
_CHANNEL_SPELLING = {c.lower(): c for c in _POSITIONS + _ROTATIONS}


@dataclass
class BvhJoint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str]
    end_site: np.ndarray | None = None


@dataclass
class BvhData:
    """A BVH file as it is: joints (parents first), channels, and the motion table (file units, degrees)."""

    joints: list[BvhJoint]
    frame_time: float
    motion: np.ndarray  # (frames, total channels)
    metadata: dict[str, Any] = field(default_factory=dict)

    def rotation_order(self, joint: int) -> str:
        """The joint's rotation channels in file order, axes it has no channel for after them (their
        angle is 0, so where they go does not matter; ``"ZYX"`` for a joint without rotations)."""
        rot = [c[0] for c in self.joints[joint].channels if c in _ROTATIONS]
        return "".join(rot) + "".join(axis for axis in "ZYX" if axis not in rot)


def parse_bvh(path: str | Path, text: str | None = None) -> BvhData:
    """Parse BVH text; errors name the file and line."""
    path = Path(path)
    if text is None:
        try:
            text = path.read_text(encoding="utf-8", errors="replace")
        except OSError as exc:
            raise ReadError(f"cannot read: {exc.strerror}", path=path) from exc
    text = text.removeprefix("\ufeff")  # a byte-order mark, as Windows tools write one
    tokens: list[tuple[str, int]] = []
    lines = text.splitlines()
    motion_line = None
    for number, text in enumerate(lines, start=1):
        if text.strip().upper() == "MOTION":
            motion_line = number
            break
        tokens.extend((t, number) for t in text.replace("{", " { ").replace("}", " } ").split())
    if not tokens or tokens[0][0].upper() != "HIERARCHY":
        raise ReadError("not a BVH file: it must start with HIERARCHY", path=path, where="line 1")
    if motion_line is None:
        raise ReadError("no MOTION section", path=path)
    joints: list[BvhJoint] = []
    stack: list[int] = []
    pos = 1

    def expect_numbers(count: int) -> np.ndarray:
        nonlocal pos
        try:
            values = np.array([float(tokens[pos + k][0]) for k in range(count)])
        except (ValueError, IndexError):
            where = tokens[min(pos, len(tokens) - 1)][1]
            raise ReadError(f"expected {count} numbers", path=path, where=f"line {where}") from None
        pos += count
        return values

    pending_end = False
    while pos < len(tokens):
        word, line = tokens[pos]
        key = word.upper()
        pos += 1
        if key in ("ROOT", "JOINT"):
            if pos >= len(tokens):
                raise ReadError(f"{word} without a name", path=path, where=f"line {line}")
            name = tokens[pos][0]
            pos += 1
            parent = stack[-1] if stack else -1
            if key == "JOINT" and parent < 0:
                raise ReadError(f"JOINT {name!r} outside a ROOT", path=path, where=f"line {line}")
            if len(joints) >= limit("joints"):
                raise ReadError(f"more than {limit('joints')} joints (set TOOLKIT_MAX_JOINTS to raise the limit)",
                                path=path, where=f"line {line}")
            joints.append(BvhJoint(name=name, parent=parent, offset=np.zeros(3), channels=[]))
            stack.append(len(joints) - 1)
        elif key == "END":
            if pos < len(tokens) and tokens[pos][0].upper() == "SITE":
                pos += 1
            pending_end = True
            stack.append(-2)
        elif key == "{":
            continue
        elif key == "}":
            if not stack:
                raise ReadError("unbalanced '}'", path=path, where=f"line {line}")
            stack.pop()
        elif key == "OFFSET":
            values = expect_numbers(3)
            if stack and stack[-1] == -2 and pending_end:
                owner = next(s for s in reversed(stack) if s >= 0)
                joints[owner].end_site = values
                pending_end = False
            elif stack and stack[-1] >= 0:
                joints[stack[-1]].offset = values
        elif key == "CHANNELS":
            value = expect_numbers(1)[0]
            if not (value == int(value) and 0 <= value <= 6):
                raise ReadError(f"CHANNELS needs a count from 0 to 6, got {tokens[pos - 1][0]!r}", path=path,
                                where=f"line {line}")
            count = int(value)
            if pos + count > len(tokens):
                raise ReadError(f"CHANNELS {count} but the file ends", path=path, where=f"line {line}")
            # Channel names in any case ("XRotation", "xposition"), as Blender's importer reads them.
            names = [_CHANNEL_SPELLING.get(tokens[pos + k][0].lower(), tokens[pos + k][0]) for k in range(count)]
            bad = [n for n in names if n not in _POSITIONS + _ROTATIONS]
            if bad:
                raise ReadError(f"unknown channel {bad[0]!r}", path=path, where=f"line {line}")
            if len(set(names)) != len(names):
                raise ReadError(f"a channel appears twice in {' '.join(names)}", path=path, where=f"line {line}")
            pos += count
            if not stack or stack[-1] < 0:
                raise ReadError("CHANNELS outside a joint", path=path, where=f"line {line}")
            joints[stack[-1]].channels = names
        else:
            raise ReadError(f"unexpected {word!r} in HIERARCHY", path=path, where=f"line {line}")
    if stack:
        raise ReadError("the HIERARCHY ends inside a joint (unbalanced braces)", path=path)
    if not joints:
        raise ReadError("no joints in HIERARCHY", path=path)
    # MOTION: Frames, Frame Time, then rows.
    header = {}
    row_start = None
    for number in range(motion_line, min(motion_line + 4, len(lines))):
        text = lines[number].strip()
        low = text.lower()
        if low.startswith("frames:"):
            header["frames"] = (text.split(":", 1)[1].strip(), number + 1)
        elif low.startswith("frame time:"):
            header["time"] = (text.split(":", 1)[1].strip(), number + 1)
            row_start = number + 1
            break
    if "frames" not in header or "time" not in header:
        raise ReadError("MOTION needs 'Frames:' and 'Frame Time:' lines", path=path, where=f"line {motion_line}")
    try:
        frames = int(header["frames"][0])
        frame_time = float(header["time"][0])
    except ValueError:
        raise ReadError("bad 'Frames:' or 'Frame Time:' value", path=path, where=f"line {header['frames'][1]}") from None
    if not 1e-6 <= frame_time <= 3600:  # NaN fails too
        raise ReadError(f"Frame Time must be a positive number of seconds (1e-6 .. 3600), got {frame_time}",
                        path=path, where=f"line {header['time'][1]}")
    width = sum(len(j.channels) for j in joints)
    if frames < 0:
        raise ReadError(f"'Frames: {frames}' must not be negative", path=path, where=f"line {header['frames'][1]}")
    check_limit("frames", frames, "'Frames:'", path=path, where=f"line {header['frames'][1]}")
    rows = [line for line in lines[row_start:] if line.strip()]
    if len(rows) < frames:
        raise ReadError(f"'Frames: {frames}' but only {len(rows)} motion rows", path=path)
    try:
        # "Frames: 0" (a hierarchy without motion) is an empty table, not a row of the wrong width.
        motion = np.array([row.split() for row in rows[:frames]], dtype=np.float64).reshape(frames, -1) \
            if frames else np.zeros((0, width))
    except ValueError:
        for k, row in enumerate(rows[:frames]):
            if len(row.split()) != width:
                raise ReadError(f"{len(row.split())} values for {width} channels", path=path,
                                where=f"line {(row_start or 0) + k + 1}") from None
        raise ReadError("non-numeric motion data", path=path) from None
    if motion.ndim != 2 or motion.shape[1] != width:
        raise ReadError(f"motion rows must have {width} values", path=path)
    if not np.all(np.isfinite(motion)):
        raise ReadError("motion data contains NaN or Inf", path=path)
    return BvhData(joints=joints, frame_time=frame_time, motion=motion.reshape(frames, width))


def bvh_text(data: BvhData, *, precision: int = 9) -> str:
    """BVH text for ``data`` (tabs, one motion row per frame)."""
    out = ["HIERARCHY"]
    children = _children(data.joints)

    def fmt(values: np.ndarray) -> str:
        return " ".join(f"{v:.{precision}f}" for v in values)

    # Depth first without recursion (a hierarchy may be thousands of joints deep).
    stack: list[tuple[int, int, bool]] = [(i, 0, False) for i, j in enumerate(data.joints) if j.parent < 0][::-1]
    while stack:
        i, depth, closing = stack.pop()
        joint = data.joints[i]
        pad = "\t" * depth
        if closing:
            if not children[i]:
                end = joint.end_site if joint.end_site is not None else np.zeros(3)
                out.extend([f"{pad}\tEnd Site", f"{pad}\t{{", f"{pad}\t\tOFFSET {fmt(end)}", f"{pad}\t}}"])
            out.append(f"{pad}}}")
            continue
        out.append(f"{pad}{'ROOT' if joint.parent < 0 else 'JOINT'} {joint.name}")
        out.append(f"{pad}{{")
        out.append(f"{pad}\tOFFSET {fmt(joint.offset)}")
        out.append(f"{pad}\tCHANNELS {len(joint.channels)} {' '.join(joint.channels)}")
        stack.append((i, depth, True))
        stack.extend((k, depth + 1, False) for k in reversed(children[i]))
    # The motion's columns follow the hierarchy as written (depth first), which need not be the
    # joints' order (a parents-first skeleton can list a sibling's subtree in between).
    order: list[int] = []
    walk = [i for i, j in enumerate(data.joints) if j.parent < 0][::-1]
    while walk:
        i = walk.pop()
        order.append(i)
        walk.extend(children[i][::-1])
    starts = np.cumsum([0] + [len(j.channels) for j in data.joints])
    motion = np.hstack([data.motion[:, starts[i]:starts[i + 1]] for i in order]) if order else data.motion
    out += ["MOTION", f"Frames: {data.motion.shape[0]}", f"Frame Time: {data.frame_time:.9g}"]
    out += [fmt(row) for row in motion]
    return "\n".join(out) + "\n"


def _children(joints: list[BvhJoint]) -> list[list[int]]:
    """Each joint's children, in file order (one pass)."""
    children: list[list[int]] = [[] for _ in joints]
    for k, j in enumerate(joints):
        if j.parent >= 0:
            children[j.parent].append(k)
    return children


def to_asset(data: BvhData, *, scale: float = 1.0, name: str = "bvh") -> Asset:
    """A skeleton (rest = OFFSETs, identity orientations) and its animation from parsed BVH."""
    count = len(data.joints)
    names = [j.name for j in data.joints]
    if len(set(names)) != count:
        seen: set[str] = set()
        dup = next(n for n in names if n in seen or seen.add(n))  # type: ignore[func-returns-value]
        raise ReadError(f"joint name {dup!r} appears twice")
    rest = np.tile(np.eye(4), (count, 1, 1))
    rest[:, :3, 3] = np.array([j.offset for j in data.joints]) * scale
    frames = data.motion.shape[0]
    rotations = np.zeros((frames, count, 4))
    rotations[..., 3] = 1.0
    translations = np.broadcast_to(rest[:, :3, 3], (frames, count, 3)).copy()
    column = 0
    orders = []
    angles = np.zeros((frames, count, 3))
    for i, joint in enumerate(data.joints):
        for k, channel in enumerate(joint.channels):
            if channel in _ROTATIONS:
                angles[:, i, _ROTATIONS.index(channel)] = np.radians(data.motion[:, column + k])
            else:
                translations[:, i, _POSITIONS.index(channel)] = data.motion[:, column + k] * scale
        column += len(joint.channels)
        orders.append(data.rotation_order(i))
    # One conversion per rotation order, not per joint (files have thousands of joints at most a few orders).
    by_order: dict[str, list[int]] = {}
    for i, order in enumerate(orders):
        by_order.setdefault(order, []).append(i)
    for order, members in by_order.items():
        rotations[:, members] = euler_to_quat(angles[:, members], order)
    tails = []
    children = _children(data.joints)
    for i, joint in enumerate(data.joints):
        kids = children[i]
        if joint.end_site is not None:
            local_tail = joint.end_site * scale
        elif kids:
            local_tail = data.joints[kids[0]].offset * scale
        else:
            local_tail = np.zeros(3)
        tails.append(local_tail)
    parents = [j.parent for j in data.joints]
    world = local_to_world(np.array(parents), rest)
    skeleton = Skeleton(names=tuple(names), parents=np.array(parents), rest_local=rest,
                        metadata={"rotation_orders": orders, "tail_offsets": np.array(tails),
                                  "tails": world[:, :3, 3] + np.array(tails)})
    skeleton, mapped = canonicalize_names(skeleton)
    fps = 1.0 / data.frame_time
    if abs(fps - round(fps)) < 0.01 * fps / 100:  # "Frame Time: .0333333" means 30 fps
        fps = float(round(fps))
    times = np.arange(frames) / fps
    clips = (Animation(name=name, fps=fps, times=times, rotations=rotations, translations=translations),) \
        if frames else ()  # "Frames: 0": the rig alone
    return Asset(skeleton=skeleton, animations=clips,
                 metadata={"source_format": "bvh", "units": "file units" if scale == 1.0 else "m", "up_axis": "Y",
                           "report": [mapped] if mapped else []})


def from_asset(asset: Asset, *, orders: list[str] | str | None = None, scale: float = 1.0) -> BvhData:
    """BVH data for an asset's skeleton and first clip (positions divided by ``scale``).

    Every joint gets three rotation channels in its order (``orders``, else the
    skeleton's ``rotation_orders``, else ZYX); joints whose translation moves
    also get position channels. Rest rotations go into the channels (BVH has
    none), so the motion is the same.
    """
    skel = asset.skeleton
    if skel is None:
        raise UsageError("BVH needs a skeleton")
    clip = asset.animations[0] if asset.animations else Animation.rest(skel)
    count = skel.joint_count
    if isinstance(orders, str):
        orders = [orders] * count
    orders = list(orders or skel.metadata.get("rotation_orders") or ["ZYX"] * count)
    rest_t, _, _ = decompose_trs(skel.rest_local)
    moving = np.max(np.abs(clip.translations - rest_t[None]), axis=0).max(axis=1) > 1e-9
    joints, columns = [], []
    tail_offsets = skel.metadata.get("tail_offsets")
    all_angles = np.zeros(clip.rotations.shape[:2] + (3,))
    by_order: dict[str, list[int]] = {}
    for i in range(count):
        by_order.setdefault(orders[i], []).append(i)
    for order, members in by_order.items():  # one conversion per rotation order
        all_angles[:, members] = np.degrees(matrix_to_euler(quat_to_matrix(clip.rotations[:, members]), order))
    for i in range(count):
        channels = []
        if moving[i] or skel.parents[i] < 0:
            channels += list(_POSITIONS)
            columns.append(clip.translations[:, i] / scale)
        channels += [f"{axis}rotation" for axis in orders[i]]
        columns.append(all_angles[:, i][:, ["XYZ".index(a) for a in orders[i]]])
        end = None if tail_offsets is None else np.asarray(tail_offsets[i]) / scale
        joints.append(BvhJoint(name=skel.names[i], parent=int(skel.parents[i]), offset=rest_t[i] / scale,
                               channels=channels, end_site=end))
    dt = float(np.median(np.diff(clip.times))) if clip.frame_count > 1 else 1.0 / clip.fps
    return BvhData(joints=joints, frame_time=dt, motion=np.hstack(columns))


def read(path: str | Path, *, scale: float = 1.0, **_: Any) -> Asset:
    """Read a ``.bvh`` file into a skeleton-only :class:`Asset` with one clip."""
    path = Path(path)
    asset = to_asset(parse_bvh(path), scale=scale, name=path.stem)
    asset.metadata["source"] = str(path)
    return asset


def write(asset: Asset, path: str | Path, *, scale: float = 1.0, orders: list[str] | str | None = None,
          **_: Any) -> None:
    """Write an asset's skeleton and first clip as BVH, atomically."""
    write_files_atomically({Path(path): bvh_text(from_asset(asset, orders=orders, scale=scale)).encode()})


register_format("bvh", (".bvh",), reader=read, writer=write)
