"""Poser figures (``.cr2``, gzipped ``.crz``) onto the canonical skeleton, with LBS weights.

What is read (see ``docs/poser.md``):

- the ``figureResFile`` OBJ (a colon path resolved against the folder holding
  ``Runtime``, walking up from the CR2; then the CR2's own folder; then
  ``geometry=``), the first pass of ``actor`` blocks (actor -> OBJ group), the
  second pass (``parent``, ``origin``, ``endPoint``, ``orientation``, channels),
  and the ``figure`` block (``root``, ``addChild``, ``weld``);
- per actor, the rotation order (the order of its ``rotateX/Y/Z`` channels is
  the order they are applied, twist first), channel limits, and the joint
  zones: ``sphereMatsRaw`` inner/outer ellipsoids on its own ``joint*``/``twist*``
  channels, and Poser 9+ ``weightMap`` blocks.

Units: 1 PNU = 8.6 ft = 2.62128 m (``scale=``). Rest pose: the figure's own,
joint axes aligned with the world (Poser ``orientation`` is kept in
``skeleton.metadata["orientations"]``).

LBS weights (Poser's joint system is not LBS), per joint between an actor and
its parent:

- a vertex starts on the bone of its face group; a vertex shared by several
  groups averages their weights;
- with sphere zones, parent-group vertices take the child's weight ``z``: 1
  inside the inner ellipsoid, 0 outside the outer, smoothstep between;
- with a weight map, the map's weights replace ``z`` for the vertices it lists;
- otherwise the weight falls off along the child's bone across the joint
  plane: ``w_child = smoothstep((s + h) / 2h)`` at signed distance ``s`` past the
  joint, ``h`` = a quarter of the shorter bone (at most 4 cm), limited
  sideways to 1.5 times the child part's radius near the joint.
"""
from __future__ import annotations

import logging
import re
from contextlib import nullcontext
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import safety
from ..canonical import CANONICAL_JOINT_NAMES, MIN_CANONICAL_MATCHES, canonical_joints, match_joint_names
from ..conventions import POSER_UNIT_METERS
from ..errors import ReadError, UsageError
from ..limits import limit
from ..model import Asset, BlendShape, Mesh, Skeleton, Skin
from ..model.tracks import SHAPE_PREFIX
from ..ops.rig import RigJoint, auto_rig, synthesize_weights  # noqa: F401 (auto_rig: re-exported)
from ..safety import OutsideRootError
from ..ops.arrays import sorted_unique
from ..ops.weights import compact_influences
from . import _child, register_format
from .obj import parse_obj, to_mesh
from ._gc import paused_gc
from .poser_grammar import Node, numbers, parse, read_text
from .poser_zones import ChannelZone, bend_weight, has_angles
from .poser_zones import sphere_zone as sphere_zone  # re-exported: it lived here

if TYPE_CHECKING:  # pragma: no cover
    from ..model.tracks import EulerTracks

log = logging.getLogger(__name__)

_NOT_BONES = ("CenterOfMass", "GoalCenterOfMass")
#: Poser object kinds that may carry geometry of their own (``objFileGeom``, ``geomCustom``).
PROP_KINDS = ("prop", "hairProp")
#: Poser object kinds that steer a figure (IK handles, controllers, deformers): reported, left out.
CONTROL_KINDS = ("controlProp", "controlHandleProp", "magnetDeformerProp", "magnetBaseProp", "magnetZoneProp",
                 "waveDeformerProp", "forceFieldProp", "groupingProp", "coneForceFieldProp")
#: Scene objects a figure file may hold: skipped.
SCENE_KINDS = ("light", "camera")


@dataclass
class Actor:
    """One Poser actor (body part or bone), in Poser units."""

    name: str
    line: int
    group: str | None = None
    parent: str | None = None
    origin: np.ndarray | None = None
    end_point: np.ndarray | None = None
    orientation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation_order: str = "ZYX"           # our convention: matrix product left to right
    limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    pose: dict[str, float] = field(default_factory=dict)  # rotateX/Y/Z values at frame 0, degrees
    inner: np.ndarray | None = None      # 4x4 column-vector ellipsoid matrix (unit sphere -> zone)
    outer: np.ndarray | None = None
    weight_maps: dict[str, dict[int, float]] = field(default_factory=dict)
    zone_maps: list[str] = field(default_factory=list)  # weight maps its own joint channels use
    zones: list[ChannelZone] = field(default_factory=list)  # its own joint channels' zones (with its parent)
    morphs: dict[str, float] = field(default_factory=dict)  # targetGeom name -> its dial's value at frame 0


@dataclass
class PoserProp:
    """A ``prop`` or ``hairProp`` of a figure file: its geometry and the actor it hangs from (Poser units)."""

    name: str
    kind: str
    line: int
    parent: str | None = None
    geometry: str | None = None          # objFileGeom file specifier
    custom: Node | None = None           # geomCustom block (an embedded OBJ)
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class PoserFigure:
    """What a CR2 holds, before mapping onto the canonical skeleton."""

    path: Path
    version: str
    geometry: str | None
    actors: dict[str, Actor]
    root: str | None
    welds: list[tuple[str, str]]
    skipped: list[str]
    props: dict[str, PoserProp] = field(default_factory=dict)
    controls: list[str] = field(default_factory=list)  # control objects ("controlProp CenterOfMass")
    bulges: list[str] = field(default_factory=list)    # "actor.channel" joint channels with doBulge 1
    jcms: list[str] = field(default_factory=list)      # "actor.morph" morphs driven by other dials (valueOp*)


def _bare(name: str) -> str:
    return name.split(":", 1)[0]


def _sphere_matrix(values: list[float]) -> np.ndarray:
    # sphereMatsRaw rows are row-vector matrices (translation in the last row).
    return np.asarray(values, dtype=np.float64).reshape(4, 4).T


def _channel_value(channel: Node) -> float | None:
    keys = channel.first("keys")
    if keys is not None:
        for k in keys.all("k"):
            if len(k.args) >= 2 and k.args[0] in ("0", "0.0"):
                try:
                    return float(k.args[1])
                except ValueError:
                    return None
    init = channel.first("initValue")
    if init is None or not init.args:
        return None
    try:
        return float(init.args[0])
    except ValueError:
        return None


def parse_figure(path: str | Path, text: str | None = None) -> PoserFigure:
    """Parse a CR2/CRZ into a :class:`PoserFigure` (no geometry read yet)."""
    path = Path(path)
    tree = parse(read_text(path) if text is None else text, path, ignore=frozenset({"d"}))
    version = ""
    v = tree.first("version")
    if v is not None and v.first("number") is not None:
        version = " ".join(v.first("number").args)
    res = tree.first("figureResFile")
    geometry = " ".join(res.args) if res is not None and res.args else None
    actors: dict[str, Actor] = {}
    skipped: list[str] = []
    declared: list[tuple[str, str | None, int]] = []
    props: dict[str, PoserProp] = {}
    controls: dict[str, str] = {}
    bulges: list[str] = []
    jcms: list[str] = []
    for node in tree:
        if node.key in PROP_KINDS and node.children is not None:
            _read_prop(node, props, path)
            continue
        if node.key in CONTROL_KINDS or node.key in SCENE_KINDS or (node.key.endswith("Prop") and node.args):
            name = _bare(node.args[0]) if node.args else ""
            controls.setdefault(name, node.key)
            skipped.append(f"{node.key} {name}".strip())
            continue
        if node.key != "actor" or not node.args or node.children is None:
            continue
        name = _bare(node.args[0])
        if name not in actors and len(actors) >= limit("joints"):
            raise ReadError(f"more than {limit('joints')} actors (set TOOLKIT_MAX_JOINTS to raise the limit)",
                            path=path, where=f"line {node.line}")
        actor = actors.setdefault(name, Actor(name=name, line=node.line))
        handler = node.first("geomHandlerGeom")
        if handler is not None and len(handler.args) >= 2:
            actor.group = handler.args[1]
        if node.first("objFileGeom") is not None or node.first("geomCustom") is not None:
            # An actor with geometry of its own (spec formats 3 and 4): a rigid part on its own joint.
            _read_prop(node, props, path, key=f"actor {name}")
            props[f"actor {name}"].parent = name
        parent = node.first("parent")
        if parent is not None and parent.args:
            actor.parent = None if parent.args[0] == "UNIVERSE" else _bare(parent.args[0])
            declared.append((actor.name, actor.parent, parent.line))
        for key, attr in (("origin", "origin"), ("endPoint", "end_point"), ("orientation", "orientation")):
            found = node.first(key)
            if found is not None:
                value = np.array(numbers(found, 3, path, f"actor {name!r} {key}"))
                if key != "orientation":
                    _check_position(value, f"actor {name!r} {key}", path, found.line)
                setattr(actor, attr, value)
        for wmap in node.all("weightMap"):
            entries = {}
            for row in wmap.all("v"):
                if len(row.args) >= 2:
                    index, value = numbers(row, 2, path, f"actor {name!r} weightMap {' '.join(wmap.args[:1])} v")
                    entries[int(index)] = value
            if wmap.args:
                actor.weight_maps[wmap.args[0]] = entries
        channels = node.first("channels")
        if channels is None:
            continue
        order = []
        for channel in channels:
            kind = channel.key
            if kind.startswith("joint") and channel.children is not None:
                bulge = channel.first("doBulge")
                if bulge is not None and bulge.args[:1] == ["1"]:
                    bulges.append(f"{name}.{channel.args[0] if channel.args else kind}")
            elif kind == "targetGeom" and channel.children is not None and any(
                    c.key.startswith("valueOp") for c in channel):
                jcms.append(f"{name}.{channel.args[0] if channel.args else kind}")
            if kind == "targetGeom" and channel.children is not None and channel.args:
                actor.morphs[channel.args[0]] = _channel_value(channel) or 0.0
            if kind in ("rotateX", "rotateY", "rotateZ"):
                order.append(kind[-1])
                lo, hi = channel.first("min"), channel.first("max")
                if lo is not None and hi is not None and lo.args and hi.args:
                    try:
                        actor.limits[kind] = (float(lo.args[0]), float(hi.args[0]))
                    except ValueError:
                        pass
                value = _channel_value(channel)
                if value:
                    actor.pose[kind] = value
            elif kind.startswith(("joint", "twist")) and channel.args and "_" not in channel.args[0]:
                # The actor's own joint with its parent (parent-side entries are named CHILD_jointx).
                _read_zone(channel, actor, path)
                spheres = channel.first("sphereMatsRaw")
                if spheres is None:
                    zones = channel.first("zones")
                    spherezone = zones.first("spherezone") if zones is not None else None
                    spheres = spherezone.first("sphereMatsRaw") if spherezone is not None else None
                if spheres is not None and actor.inner is None and kind.startswith("joint"):
                    values = numbers(spheres, 32, path, f"actor {name!r} sphereMatsRaw")
                    actor.inner, actor.outer = _sphere_matrix(values[:16]), _sphere_matrix(values[16:])
                zones = channel.first("zones")
                if zones is not None:
                    for wz in zones.all("weightmapzone"):
                        mapname = wz.first("mapname")
                        if mapname is not None and mapname.args:
                            actor.zone_maps.append(mapname.args[0])
        if len(order) == 3:
            # Channels are applied in file order (twist first): R = R_last @ ... @ R_first.
            actor.rotation_order = "".join(reversed(order))
    for name, parent, line in declared:
        if parent is not None and parent not in actors and parent not in _NOT_BONES and parent not in controls \
                and parent not in props:
            raise ReadError(f"parent {parent!r} is not an actor of this figure", path=path,
                            where=f"line {line}: actor {name!r}")
        if parent is not None and (parent in controls or parent in props):
            skipped.append(f"actor {name} (under {controls.get(parent, 'prop')} {parent})")
            actors[name].parent = None
    root = None
    welds: list[tuple[str, str]] = []
    for figure in tree.all("figure"):  # a pose file's second block has an empty one
        r = figure.first("root")
        if r is not None and r.args:
            root = _bare(r.args[0])
        for add in figure.all("addChild"):
            if len(add.args) < 2:
                raise ReadError("addChild needs a child and a parent", path=path, where=f"line {add.line}")
            child, parent = _bare(add.args[0]), _bare(add.args[1])
            if child in _NOT_BONES or parent in _NOT_BONES or child in controls or parent in controls:
                continue
            if child in props:
                props[child].parent = parent
                continue
            if child not in actors:
                raise ReadError(f"addChild names {child!r}, which is not an actor of this figure", path=path,
                                where=f"line {add.line}")
            if parent in props:
                continue
            actors[child].parent = parent
        for weld in figure.all("weld"):
            if len(weld.args) >= 2:
                welds.append((_bare(weld.args[0]), _bare(weld.args[1])))
    for prop in props.values():
        if prop.parent is not None and prop.parent not in actors:
            skipped.append(f"{prop.kind} {prop.name} (its parent {prop.parent!r} is not a body part)")
            prop.parent = None
    for actor in actors.values():
        if actor.parent is not None and actor.parent not in actors:
            raise ReadError(f"parent {actor.parent!r} is not an actor of this figure", path=path,
                            where=f"actor {actor.name!r} (line {actor.line})")
    _check_cycles(actors, path)
    return PoserFigure(path=path, version=version, geometry=geometry, actors=actors, root=root,
                       welds=welds, skipped=skipped, props=props,
                       controls=[f"{kind} {name}" for name, kind in controls.items()], bulges=bulges, jcms=jcms)



def morph_deltas(text: str) -> dict[tuple[str, str], np.ndarray]:
    """Every ``targetGeom`` delta of a figure file: ``(actor, morph) -> (N, 4)`` rows ``index dx dy dz``.

    The grammar drops ``d`` lines to read a rig fast (they are most of a CR2); this pass
    finds each morph's ``deltas { ... }`` block and converts it in one go. Poser units.
    """
    return _convert_deltas(text, _delta_blocks(text))


def _delta_blocks(text: str) -> list[tuple[str, str, int, int]]:
    """Each morph's ``deltas`` block, in file order: ``(actor, morph, index of its "{", index of its "}")``."""
    blocks = []
    heads = _morph_heads(text)
    actor = None
    for k, (_, head_end, kind, line_rest) in enumerate(heads):
        rest = line_rest.split()
        if kind != "targetGeom":
            actor = _bare(rest[0]) if kind == "actor" and rest else None
            continue
        if actor is None or not rest:
            continue
        stop = heads[k + 1][0] if k + 1 < len(heads) else len(text)
        start = text.find("deltas", head_end, stop)
        opened = text.find("{", start, stop) if start >= 0 else -1
        closed = text.find("}", opened, stop) if opened >= 0 else -1
        if closed >= 0:
            blocks.append((actor, rest[0], opened, closed))
    return blocks


def _convert_deltas(text: str, blocks: list[tuple[str, str, int, int]],
                    lines_before: int = 0) -> dict[tuple[str, str], np.ndarray]:
    """:func:`morph_deltas` of ``blocks``; ``lines_before``: the delta lines of the blocks before them (the limit)."""
    import warnings

    from ..limits import check_limit

    out: dict[tuple[str, str], np.ndarray] = {}
    total = lines_before
    for actor, morph, opened, closed in blocks:
        where = f"actor {actor!r} targetGeom {morph!r}"
        # Counted before they are converted (numbers parsed without a Python string per token).
        total += text.count("\n", opened, closed)
        check_limit("morph_deltas", total, "morph delta lines", where=where)
        body = text[opened + 1:closed].replace("d", " ")
        if not body.strip():
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", DeprecationWarning)
                values = np.fromstring(body, dtype=np.float64, sep=" ")
        except (ValueError, DeprecationWarning):
            raise ReadError("a morph delta is not 'd INDEX DX DY DZ'", where=where) from None
        if values.size % 4 or not np.all(np.isfinite(values)):
            raise ReadError("morph deltas must be 'd INDEX DX DY DZ' of finite numbers", where=where)
        out[(actor, morph)] = values.reshape(-1, 4)
    return out


#: The lines that open an actor, a prop, the figure block or a morph, for :func:`morph_deltas`: the
#: definition :func:`_morph_heads` finds faster (a test compares them).
_MORPH_HEADS = re.compile(r"^[ \t]*(actor|prop|hairProp|figure|targetGeom)\b([^\r\n]*)", re.M)
_HEAD_WORDS = ("actor", "prop", "hairProp", "figure", "targetGeom")


def _morph_heads(text: str) -> list[tuple[int, int, str, str]]:
    """What ``_MORPH_HEADS.finditer(text)`` finds, as ``(line start, line end, keyword, rest of the line)``.

    Each keyword is found with ``str.find`` (a C scan; the regular expression tried every
    position of a 4 MB CR2, 0.03-0.06 s on PHF) and kept where it starts its line after blanks
    and ends a word.
    """
    found = []
    for word in _HEAD_WORDS:
        at = text.find(word)
        while at >= 0:
            after = at + len(word)
            start = at
            while start > 0 and text[start - 1] in " \t":
                start -= 1
            if (start == 0 or text[start - 1] == "\n") and not (after < len(text) and _WORD_CHAR(text[after])):
                end = text.find("\n", after)
                end = len(text) if end < 0 else end
                cr = text.find("\r", after, end)
                end = end if cr < 0 else cr
                found.append((start, end, word, text[after:end]))
            at = text.find(word, after)
    found.sort()
    return found


def _WORD_CHAR(char: str) -> bool:
    """A character ``\\b`` counts as part of a word (str patterns: Unicode word characters)."""
    return char.isalnum() or char == "_"


def morph_shapes(figure: PoserFigure, mesh: Mesh, deltas: dict[tuple[str, str], np.ndarray], *, scale: float,
                 wanted: str = "all") -> tuple[tuple[BlendShape, ...], list[str]]:
    """The figure's morphs as blend shapes of its body mesh, named ``actor.morph``, weighted by their dials.

    A delta's index counts the vertices of its actor's OBJ group in file order (the order
    of their ``v`` lines); each lands on every split copy of that vertex. ``wanted`` is
    ``all``, ``none`` or comma-separated names (``head.Frown`` or just ``Frown``).
    Returns the shapes and report lines (morphs left out, and why).
    """
    report: list[str] = []
    if wanted == "none":
        return (), report
    names = None if wanted == "all" else {w.strip() for w in wanted.split(",") if w.strip()}
    source = mesh.source_vertex if mesh.source_vertex is not None else np.arange(mesh.vertex_count)
    order = np.argsort(source, kind="stable")
    sorted_source = source[order]
    group_vertices: dict[str, np.ndarray] = {}
    if mesh.face_groups is not None:
        # Each group's OBJ vertices ascending, from one sort of (group, OBJ vertex) keys of all face corners.
        span = int(source.max()) + 1 if source.size else 1
        key = sorted_unique(np.repeat(mesh.face_groups.astype(np.int64), 3) * span
                            + source[mesh.faces].reshape(-1))
        bounds = np.searchsorted(key // span, np.arange(len(mesh.group_names) + 1))
        obj_vertices = key % span
        for g, group in enumerate(mesh.group_names):
            group_vertices[group] = obj_vertices[bounds[g]:bounds[g + 1]]
    shapes, empty, misfit, found = [], 0, [], set()
    for actor_name, actor in figure.actors.items():
        for morph, value in actor.morphs.items():
            full = f"{actor_name}.{morph}"
            if names is not None and full not in names and morph not in names:
                continue
            found.update({full, morph})
            rows = deltas.get((actor_name, morph))
            if rows is None or rows.size == 0:
                empty += 1
                continue
            members = group_vertices.get(actor.group or actor_name)
            index = rows[:, 0].astype(np.int64)
            if members is None or index.min() < 0 or index.max() >= members.size:
                misfit.append(f"{full} (index {int(index.max())} of {0 if members is None else members.size})")
                continue
            obj_vertex = members[index]
            lo = np.searchsorted(sorted_source, obj_vertex, side="left")
            hi = np.searchsorted(sorted_source, obj_vertex, side="right")
            counts = hi - lo
            starts = np.repeat(lo - (np.cumsum(counts) - counts), counts)
            ours = order[starts + np.arange(int(counts.sum()))]
            offsets = np.repeat(rows[:, 1:] * scale, counts, axis=0)
            ours, first = np.unique(ours, return_index=True)  # a vertex listed twice keeps its first delta
            shapes.append(BlendShape(name=full, offsets=offsets[first], indices=ours, default_weight=value))
    if names is not None:
        unknown = sorted(n for n in names if n not in found)
        if unknown:
            raise UsageError(f"--morphs names {', '.join(unknown)}, which the figure does not have")
    if empty:
        report.append(f"{empty} morphs have no deltas (dials only); left out")
    if misfit:
        report.append(f"{len(misfit)} morphs index vertices their body part does not have (made for other "
                      f"geometry); left out: {', '.join(misfit[:5])}{' ...' if len(misfit) > 5 else ''}")
    if shapes:
        set_ = [s.name for s in shapes if s.default_weight]
        report.append(f"{len(shapes)} morphs read as blend shapes" +
                      (f" ({len(set_)} dialled: {', '.join(set_[:5])}{' ...' if len(set_) > 5 else ''})" if set_ else ""))
    return tuple(shapes), report

def _read_zone(channel: Node, actor: Actor, path: Path) -> None:
    """Keep the zone of one of the actor's own joint channels (``jointZ jointz``, ``twistX twistx``)."""
    kind = "twist" if channel.key.startswith("twist") else "joint"
    zone = ChannelZone(kind=kind, axis=channel.key[-1].upper(), line=channel.line)
    where = f"actor {actor.name!r} {channel.key}"
    center = channel.first("center")
    if center is not None:
        zone.center = np.array(numbers(center, 3, path, f"{where} center"))
    angles = channel.first("angles")
    if angles is not None and kind == "joint":
        zone.angles = tuple(numbers(angles, 4, path, f"{where} angles"))
    for key in ("startPt", "endPt"):
        found = channel.first(key)
        if found is not None and kind == "twist":
            setattr(zone, "start" if key == "startPt" else "end", numbers(found, 1, path, f"{where} {key}")[0])
    spheres = channel.first("sphereMatsRaw")
    zones = channel.first("zones")
    if spheres is None and zones is not None:
        spherezone = zones.first("spherezone")
        spheres = spherezone.first("sphereMatsRaw") if spherezone is not None else None
    if spheres is not None:
        values = numbers(spheres, 32, path, f"{where} sphereMatsRaw")
        zone.inner, zone.outer = _sphere_matrix(values[:16]), _sphere_matrix(values[16:])
    if zones is not None:
        for wz in zones.all("weightmapzone"):
            mapname = wz.first("mapname")
            if mapname is not None and mapname.args:
                zone.maps.append(mapname.args[0])
    if zone.center is None and actor.origin is not None:
        zone.center = actor.origin.copy()
    for label, value in (("center", zone.center), ("angles", zone.angles), ("sphereMatsRaw", zone.inner),
                         ("sphereMatsRaw", zone.outer), ("startPt", zone.start), ("endPt", zone.end)):
        if value is not None and not np.all(np.isfinite(np.asarray(value, dtype=np.float64))):
            raise ReadError(f"{where} {label} is not finite", path=path, where=f"line {channel.line}")
    for label, value in (("center", zone.center), ("startPt", zone.start), ("endPt", zone.end)):
        if value is not None:
            _check_position(value, f"{where} {label}", path, channel.line)
    actor.zones.append(zone)


#: The largest coordinate a figure's joint positions may have, Poser native units (1e6 PNU is 2,600 km): larger
#: finite values are no figure's, and squaring them (a bone's length) overflows float64.
MAX_POSITION_PNU = 1e6


def _check_position(value: np.ndarray, what: str, path: Path, line: int) -> None:
    """A ReadError unless every coordinate of ``value`` is finite and within :data:`MAX_POSITION_PNU`."""
    value = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(value)) or np.any(np.abs(value) > MAX_POSITION_PNU):
        raise ReadError(f"{what} {' '.join(f'{x:g}' for x in value.ravel())} is not a position (each coordinate "
                        f"finite and within ±{MAX_POSITION_PNU:g} PNU)", path=path, where=f"line {line}")


def _read_prop(node: Node, props: dict[str, PoserProp], path: Path, key: str | None = None) -> None:
    """Merge one ``prop``/``hairProp`` block (declaratory or definitive) into ``props`` (under ``key``)."""
    name = _bare(node.args[0]) if node.args else f"{node.key}@{node.line}"
    prop = props.setdefault(key or name, PoserProp(name=name, kind=node.key, line=node.line))
    geom = node.first("objFileGeom")
    if geom is not None and len(geom.args) >= 3:
        prop.geometry = " ".join(geom.args[2:])
    custom = node.first("geomCustom")
    if custom is not None and custom.children is not None:
        prop.custom = custom
    parent = node.first("parent") or node.first("smartparent")
    if parent is not None and parent.args and key is None:
        prop.parent = None if parent.args[0] == "UNIVERSE" else _bare(parent.args[0])
    channels = node.first("channels")
    if channels is not None and key is None:
        for channel in channels:
            if channel.key in ("translateX", "translateY", "translateZ"):
                value = _channel_value(channel)
                if value:
                    prop.translation["XYZ".index(channel.key[-1])] = value


def _check_cycles(actors: dict[str, Actor], path: Path) -> None:
    """A ReadError naming the cycle if the parent links loop (each actor visited once)."""
    state: dict[str, int] = {}  # 1: on the current walk, 2: known to reach a root
    for actor in actors.values():
        walk, current = [], actor.name
        while current is not None and state.get(current) is None:
            state[current] = 1
            walk.append(current)
            current = actors[current].parent
        if current is not None and state[current] == 1:
            cycle = walk[walk.index(current):] + [current]
            raise ReadError(f"the hierarchy has a cycle: {' -> '.join(cycle)}", path=path,
                            where=f"actor {actor.name!r}")
        for name in walk:
            state[name] = 2


def runtime_root(cr2: Path) -> Path:
    """The folder a figure may read from: the nearest ``Runtime`` folder above it, else its own folder."""
    folder = cr2.resolve().parent
    for candidate in [folder, *folder.parents]:
        if candidate.name.lower() == "runtime":
            return candidate
    return folder


def resolve_geometry(cr2: Path, res: str | None, explicit: str | Path | None = None, *,
                     what: str = "figureResFile") -> Path:
    """Where the figure's OBJ is: Runtime-relative, beside the CR2, or ``explicit``; errors list every try.

    ``res`` may be in double quotes (as Poser writes a path with spaces). A ``figureResFile`` must name
    a file inside the figure's :func:`runtime_root` (or a folder the
    :mod:`toolkit.safety` session allows); ``explicit`` (``--geometry``) is the user's own choice.
    """
    from .. import safety

    tried: list[Path] = []
    root = runtime_root(cr2)
    outside: list[Path] = []

    def usable(candidate: Path) -> bool:
        tried.append(candidate)
        if not candidate.is_file():
            return False
        if safety.is_allowed(candidate, root):
            return True
        outside.append(candidate)
        return False

    if res and len(res) >= 2 and res[0] == res[-1] == '"':
        res = res[1:-1]   # Poser writes a path with spaces in quotes: ":Runtime:Geometries:My Figure:x.obj"
    if res:
        parts = [p for p in res.replace("\\", ":").replace("/", ":").split(":") if p]
        if parts and parts[0] == "Runtime":
            for folder in [cr2.resolve().parent, *cr2.resolve().parents]:
                candidate = folder.joinpath(*parts)
                if usable(candidate):
                    return candidate
        elif parts:
            candidate = cr2.parent.joinpath(*parts)
            if usable(candidate):
                return candidate
        if parts and parts[-1] not in ("..", "."):
            candidate = cr2.parent / parts[-1]
            if usable(candidate):
                return candidate
    if explicit is not None:
        tried.append(Path(explicit))
        if Path(explicit).is_file():
            return Path(explicit)
    if outside:  # the figure cannot be read without its geometry: an error even with skip_outside
        raise safety.OutsideRootError(f"{outside[0].resolve()} is outside the figure's Runtime {root}; refusing to "
                                      f"read it (--allow-path DIR allows a folder, --geometry PATH names the OBJ "
                                      f"yourself)", path=cr2, where=f"{what} {res}")
    listed = "; ".join(str(t) for t in dict.fromkeys(tried)) or "(the CR2 names no figureResFile)"
    raise ReadError(f"geometry {res!r} not found; tried: {listed}. Pass geometry=PATH (--geometry)", path=cr2)


def build_asset(figure: PoserFigure, mesh: Mesh, *, scale: float, max_influences: int = 4,
                canonical_only: bool = False, require_canonical: bool = False, angles: bool = True) -> Asset:
    """Map a parsed figure and its OBJ mesh (already in meters) onto a skeleton with LBS weights.

    ``angles=False`` ignores the joints' ``angles`` blend zones (weights fall off
    along the bone where a joint has no sphere zone), as the reader did before it
    read them; kept for comparison pictures.
    """
    path = figure.path
    report: list[str] = []
    actors = {n: a for n, a in figure.actors.items() if n not in _NOT_BONES}
    groups = set(mesh.group_names)
    for actor in actors.values():
        if actor.origin is None:
            if actor.name == "BODY":
                actor.origin = np.zeros(3)
            else:
                raise ReadError("actor has no origin (joint pivot)", path=path,
                                where=f"actor {actor.name!r} (line {actor.line})")
    bones = [n for n in actors if n == "BODY" or actors[n].group in groups or any(
        a.parent == n for a in actors.values()) or actors[n].parent is not None]
    match = match_joint_names([n for n in bones if n != "BODY"] + (["BODY"] if "BODY" in bones else []))
    human = len(match.mapping) >= MIN_CANONICAL_MATCHES
    if not human and require_canonical:
        raise ReadError(f"not a human figure: only {len(match.mapping)} actors map onto the canonical skeleton "
                        f"(at least {MIN_CANONICAL_MATCHES} needed)", path=path)
    # Order: canonical joints in canonical order (synthesizing the missing), then extras parents-first.
    rig: list[RigJoint] = []
    index: dict[str, int] = {}
    source_names: list[str] = []

    def actor_tail(actor: Actor) -> np.ndarray:
        end = actor.end_point if actor.end_point is not None else actor.origin
        return end * scale

    if human:
        to_canonical = dict(match.mapping)
        from_canonical = {c: s for s, c in to_canonical.items()}
        canonical_parent = {j.name: j.parent for j in canonical_joints()}
        synthesized = []
        for name in CANONICAL_JOINT_NAMES:
            parent_name = canonical_parent[name]
            parent = index[parent_name] if parent_name is not None else -1
            if name in from_canonical:
                actor = actors[from_canonical[name]]
                rig.append(RigJoint(name=name, parent=parent, head=actor.origin * scale, tail=actor_tail(actor),
                                    group=actor.group if actor.group in groups else None,
                                    inner=None if actor.inner is None else _scaled(actor.inner, scale),
                                    outer=None if actor.outer is None else _scaled(actor.outer, scale)))
                source_names.append(actor.name)
            else:
                head = _synthesized_head(name, from_canonical, actors, scale, rig, index)
                rig.append(RigJoint(name=name, parent=parent, head=head, tail=head.copy()))
                source_names.append(name)
                synthesized.append(name)
            index[name] = len(rig) - 1
        extras = [n for n in bones if n not in to_canonical and n in actors]
        if synthesized:
            report.append(f"synthesized {len(synthesized)} canonical joints the figure lacks: {', '.join(synthesized)}")
    else:
        report.append(f"not a human figure ({len(match.mapping)} actors match canonical names): imported as a "
                      f"generic rig")
        to_canonical = {}
        extras = [n for n in bones if not (n == "BODY" and not actors[n].group)]
    if extras and canonical_only and human:
        report.append(f"dropped {len(extras)} non-canonical joints: {', '.join(extras)}")
        extras = []
    pending = list(extras)
    while pending:
        progressed = False
        for name in list(pending):
            actor = actors[name]
            parent_key = to_canonical.get(actor.parent, actor.parent)
            if actor.parent is None or parent_key in index or (not human and actor.parent not in extras):
                parent = index.get(parent_key, -1)
                rig.append(RigJoint(name=name, parent=parent, head=actor.origin * scale, tail=actor_tail(actor),
                                    group=actor.group if actor.group in groups else None,
                                    inner=None if actor.inner is None else _scaled(actor.inner, scale),
                                    outer=None if actor.outer is None else _scaled(actor.outer, scale)))
                source_names.append(name)
                index[name] = len(rig) - 1
                pending.remove(name)
                progressed = True
        if not progressed:
            raise ReadError(f"cannot place joints {pending} under their parents", path=path)
    if human and extras:
        report.append(f"{len(extras)} extra (non-canonical) joints kept: {', '.join(extras)}")
    # Weight maps named by a joint's own zones, on the parent's group vertices.
    for joint, src in zip(rig, source_names):
        actor = actors.get(src)
        if actor is None or not actor.zone_maps or joint.parent < 0:
            continue
        parent_actor = actors.get(source_names[joint.parent])
        for name in actor.zone_maps:
            # Each actor holds the map's values on its own group's vertices.
            if parent_actor is not None and name in parent_actor.weight_maps:
                joint.weight_map = parent_actor.weight_maps[name]
            if name in actor.weight_maps:
                joint.own_weight_map = actor.weight_maps[name]
                if joint.weight_map is None:
                    joint.weight_map = {}
    zone_kinds = attach_zones(rig, [actors.get(s) for s in source_names], scale, angles=angles)
    unmapped_groups = [g for g in mesh.group_names if g not in {j.group for j in rig}]
    if unmapped_groups:
        raise ReadError(f"OBJ groups {unmapped_groups[:5]} belong to no actor of the figure", path=path)
    dense = synthesize_weights(mesh, rig)
    rows, cols = np.nonzero(dense > 1e-9)
    per_vertex = np.bincount(rows, minlength=mesh.vertex_count)
    width = int(per_vertex.max())
    idx = np.zeros((mesh.vertex_count, width), dtype=np.int64)
    val = np.zeros((mesh.vertex_count, width))
    slot = np.arange(rows.size) - np.repeat(np.cumsum(per_vertex) - per_vertex, per_vertex)
    idx[rows, slot] = cols
    val[rows, slot] = dense[rows, cols]
    del dense
    raw = Skin(joint_indices=idx, weights=val)
    skin = compact_influences(raw, max_influences=max_influences, normalize=True)
    if width > max_influences:
        report.append(f"{int(np.sum(per_vertex > max_influences))} vertices had more than {max_influences} "
                      f"influences; kept the largest")
    local = np.tile(np.eye(4), (len(rig), 1, 1))
    for i, j in enumerate(rig):
        local[i, :3, 3] = j.head - (rig[j.parent].head if j.parent >= 0 else 0.0)
    skeleton = Skeleton(names=[j.name for j in rig], parents=[j.parent for j in rig], rest_local=local,
                        source_names=source_names,
                        metadata={"tails": np.array([j.tail for j in rig]),
                                  "rotation_orders": [actors[s].rotation_order if s in actors else "ZYX"
                                                      for s in source_names],
                                  "orientations": [actors[s].orientation.tolist() if s in actors else [0, 0, 0]
                                                   for s in source_names],
                                  "canonical": human, "canonical_count": 56 if human else 0,
                                  "joint_zones": zone_kinds})
    posed = sorted(n for n, a in actors.items() if a.pose)
    if posed:
        report.append(f"{len(posed)} actors carry a pose in their keys (first: {posed[0]}); the rest pose is the "
                      f"geometry's, the pose is not applied")
    if figure.skipped:
        report.append(f"skipped non-bone items: {', '.join(dict.fromkeys(figure.skipped))}")
    if figure.bulges or figure.jcms:
        report.append(f"not expressible as LBS, left out: {len(figure.bulges)} joint bulges (doBulge) and "
                      f"{len(figure.jcms)} joint-driven morphs (valueOp keys); see docs/poser.md")
    prop_meshes, prop_skins = prop_parts(figure, skeleton, scale, report)
    return Asset(skeleton=skeleton, meshes=(mesh, *prop_meshes), skins=(skin, *prop_skins),
                 metadata={"source": str(path), "source_format": "poser", "units": "m", "up_axis": "Y",
                           "poser_version": figure.version, "scale": scale, "report": report,
                           "name": path.stem})


def attach_zones(rig: list[RigJoint], actors: list[Actor | None], scale: float, *, angles: bool = True) -> list[str]:
    """Give each rig joint its Poser zones (:mod:`toolkit.io.poser_zones`) as weight functions.

    ``actors`` holds each joint's actor (None for synthesized joints); returns
    each joint's zone kind: ``"weight map"``, ``"angles"``, ``"spheres"``,
    ``"angles+spheres"``, ``"twist"`` or ``"falloff"`` (along the bone).
    """
    from ..transforms import euler_to_matrix

    kinds = []
    for joint, actor in zip(rig, actors):
        zones = [z.scaled(scale) for z in actor.zones] if actor is not None else []
        bend = [z for z in zones if z.kind == "joint"]
        has_spheres = any(z.inner is not None for z in bend)
        with_angles = angles and has_angles(zones)
        twist = any(z.kind == "twist" and z.start is not None and z.end is not None for z in zones)
        if joint.weight_map is not None:
            kinds.append("weight map")
            continue
        if not angles:
            kinds.append("spheres" if joint.inner is not None else "falloff")
            continue
        if with_angles and has_spheres:
            kinds.append("angles+spheres")
        elif with_angles or has_spheres:
            kinds.append("angles" if with_angles else "spheres")
        elif twist:
            kinds.append("twist")
        else:
            kinds.append("falloff")
            continue
        frame = euler_to_matrix(np.radians(actor.orientation), actor.rotation_order)

        def zone(points: np.ndarray, zones: list[ChannelZone] = zones, frame: np.ndarray = frame) -> np.ndarray:
            return bend_weight(zones, points, frame)

        joint.zone = zone
        if with_angles:
            def own(points: np.ndarray, zones: list[ChannelZone] = zones, frame: np.ndarray = frame) -> np.ndarray:
                return bend_weight(zones, points, frame, own_part=True)

            joint.own_zone = own
    return kinds


def prop_parts(figure: PoserFigure, skeleton: Skeleton, scale: float,
               report: list[str]) -> tuple[list[Mesh], list[Skin]]:
    """The figure's props with geometry as meshes bound rigidly (one influence) to their parent actor's joint.

    Geometry is the prop's ``objFileGeom`` OBJ (resolved like ``figureResFile``)
    or its embedded ``geomCustom``, in meters, moved by the prop's frame-0
    translation; a prop whose parent is not a joint hangs from the root. A prop
    whose geometry cannot be read is reported and left out. (Control objects
    are in ``figure.skipped``, reported by :func:`build_asset`.)
    """
    meshes: list[Mesh] = []
    skins: list[Skin] = []
    by_source = {s: i for i, s in enumerate(skeleton.source_names or skeleton.names)}
    left_out: list[str] = []
    for prop in figure.props.values():
        try:
            if prop.custom is not None:
                text = "\n".join(" ".join([n.key, *n.args]) for n in prop.custom
                                  if n.key in ("v", "vt", "vn", "f", "g", "usemtl"))
                data = parse_obj(figure.path, text=text)
            elif prop.geometry is not None:
                data = parse_obj(resolve_geometry(figure.path, prop.geometry,
                                                  what=f"{prop.kind} {prop.name}: objFileGeom"))
            else:
                left_out.append(f"{prop.kind} {prop.name} (no geometry)")
                continue
            mesh = to_mesh(data, scale=scale, name=prop.name, root=runtime_root(figure.path))
        except OutsideRootError as exc:  # outside the Runtime: an error, unless outside references are skipped
            session = safety.current()
            if session is None or not session.skip_outside:
                raise
            session.outside.append(safety.OutsideReference(source=str(figure.path), where=exc.where or prop.name,
                                                           target=exc.message.split(" is outside")[0]))
            left_out.append(f"{prop.kind} {prop.name} (geometry outside the Runtime)")
            continue
        except ReadError as exc:
            left_out.append(f"{prop.kind} {prop.name} ({exc})")
            continue
        if mesh.vertex_count == 0:
            left_out.append(f"{prop.kind} {prop.name} (no vertices)")
            continue
        mesh = replace(mesh, points=mesh.points + prop.translation * scale)
        joint = by_source.get(prop.parent, 0) if prop.parent is not None else 0
        if prop.parent is None or prop.parent not in by_source:
            report.append(f"{prop.kind} {prop.name}: no parent body part; bound to {skeleton.names[joint]}")
        meshes.append(mesh)
        skins.append(Skin(joint_indices=np.full((mesh.vertex_count, 1), joint, dtype=np.int64),
                          weights=np.ones((mesh.vertex_count, 1))))
    if meshes:
        report.append(f"{len(meshes)} props read as rigid meshes on their parent joints: "
                      f"{', '.join(m.name for m in meshes)}")
    if left_out:
        report.append(f"props left out: {'; '.join(left_out)}")
    return meshes, skins


def _scaled(matrix: np.ndarray, scale: float) -> np.ndarray:
    out = matrix.copy()
    out[:3, :] *= scale
    return out


def _synthesized_head(name: str, from_canonical: dict[str, str], actors: dict[str, Actor], scale: float,
                      rig: list[RigJoint], index: dict[str, int]) -> np.ndarray:
    """Where a missing canonical joint goes: at its first present child, else at its parent's tail."""
    children = [j.name for j in canonical_joints() if j.parent == name]
    for child in children:
        if child in from_canonical:
            return actors[from_canonical[child]].origin * scale
    parent = next(j.parent for j in canonical_joints() if j.name == name)
    if parent is not None and parent in index:
        return rig[index[parent]].tail.copy()
    return np.zeros(3)


def read(path: str | Path, *, geometry: str | Path | None = None, scale: float = POSER_UNIT_METERS,
         max_influences: int = 4, canonical_only: bool = False, require_canonical: bool = False,
         rest: str = "figure", angles: bool = True, morphs: str = "all", **_: Any) -> Asset:
    """Read a ``.cr2`` or ``.crz`` figure and its OBJ into an :class:`Asset` (meters, +Y up).

    ``rest="t-pose"`` re-poses the arms onto the canonical T-pose
    (:func:`toolkit.ops.repose.repose_to_t_pose`); the default keeps the figure's own.
    ``angles=False`` ignores the joints' ``angles`` blend zones (see :func:`build_asset`).
    ``morphs`` (``all``, ``none`` or names) picks the ``targetGeom`` morphs read as blend
    shapes of the body mesh (:func:`morph_shapes`), weighted by their dials.
    """
    path = Path(path)
    if rest not in ("figure", "t-pose"):
        raise UsageError(f"rest must be 'figure' or 't-pose', got {rest!r}")
    with paused_gc():  # the statement tree, the OBJ's rows: freed before the collector runs again
        asset = _read(path, geometry=geometry, scale=scale, max_influences=max_influences,
                      canonical_only=canonical_only, require_canonical=require_canonical, angles=angles,
                      morphs=morphs)
    if rest == "t-pose":
        if not asset.skeleton.metadata.get("canonical"):
            raise UsageError("--rest t-pose needs a human figure that maps onto the canonical skeleton", path=path)
        from ..ops.repose import repose_to_t_pose

        asset, _ = repose_to_t_pose(asset)
    return asset


#: Figure files at least this large (characters) are read on two cores: a forked child reads the OBJ and
#: most of the morph deltas while this process parses the statements and converts the first of them
#: (PHF, 4 MB: about 0.35 s of reading -> 0.25 s).
SPLIT_READ_MIN_CHARACTERS = 1 << 20

#: The share of the delta text converted here: the statements take longer than the OBJ.
SPLIT_DELTAS_HERE = 0.15

#: The first ``figureResFile`` line: which OBJ the child reads before the statements say it.
_RES_FILE_LINE = re.compile(r"^[ \t]*figureResFile[ \t]+([^\r\n{}]*)", re.M)


def _read(path: Path, *, geometry: str | Path | None, scale: float, max_influences: int, canonical_only: bool,
          require_canonical: bool, angles: bool, morphs: str) -> Asset:
    """:func:`read` up to the rest pose."""
    text = read_text(path)
    split = _start_split_read(path, text, geometry, scale, morphs)
    mesh: Mesh | None = None
    deltas: dict[tuple[str, str], np.ndarray] | None = None
    with split.child if split is not None else nullcontext():
        figure = parse_figure(path, text)
        if split is not None and split.guess == figure.geometry:
            try:
                first = _convert_deltas(text, split.blocks[:split.middle])
            except ReadError:
                first = None   # raised below, after the OBJ's own errors, as reading in order would
            read = split.child.result()
            if isinstance(read, tuple):
                mesh, second = read
                if first is not None and second is not None:
                    deltas = {**first, **second}
    if mesh is None:   # read here: small file, no fork, another figureResFile than guessed, the child died
        mesh = _geometry(path, figure.geometry, geometry, scale)
    try:
        if deltas is None:
            deltas = morph_deltas(text) if morphs != "none" else {}
        shapes, shape_report = morph_shapes(figure, mesh, deltas, scale=scale, wanted=morphs)
    except ReadError as exc:
        raise ReadError(exc.message, path=path, where=exc.where) from None
    if shapes:
        mesh = replace(mesh, blend_shapes=shapes)
    asset = build_asset(figure, mesh, scale=scale, max_influences=max_influences, canonical_only=canonical_only,
                        require_canonical=require_canonical, angles=angles)
    asset.metadata["report"].extend(shape_report)
    return asset


def _geometry(path: Path, res: str | None, geometry: str | Path | None, scale: float) -> Mesh:
    """The figure's body mesh: its OBJ found (:func:`resolve_geometry`) and read."""
    obj_path = resolve_geometry(path, res, geometry)
    return to_mesh(parse_obj(obj_path), scale=scale, name="body",
                   root=None if geometry is not None and obj_path == Path(geometry) else runtime_root(path))


@dataclass
class _SplitRead:
    """A child reading the OBJ named by ``guess`` and the delta ``blocks`` from ``middle`` on."""

    guess: str | None
    blocks: list[tuple[str, str, int, int]]
    middle: int
    child: _child.Running


def _start_split_read(path: Path, text: str, geometry: str | Path | None, scale: float,
                      morphs: str) -> _SplitRead | None:
    """Start the child of a large figure's read, or None (a small file, or no fork here).

    The caller takes the child's result only when the parsed figure names the ``figureResFile`` guessed
    from the text; the child's errors are then the ones reading here would raise at that point, and its
    log and safety records come after the statements' own, as they would.
    """
    if len(text) < SPLIT_READ_MIN_CHARACTERS or not _child.can_fork():
        return None
    found = _RES_FILE_LINE.search(text)
    guess = (" ".join(found.group(1).split()) if found is not None else "") or None
    blocks = _delta_blocks(text) if morphs != "none" else []
    middle = _split_point(blocks)
    child = _child.start(_geometry_and_deltas, path, guess, geometry, scale, text, blocks, middle)
    return _SplitRead(guess, blocks, middle, child)


def _split_point(blocks: list[tuple[str, str, int, int]]) -> int:
    """How many of the delta ``blocks`` are converted here: :data:`SPLIT_DELTAS_HERE` of their text."""
    sizes = np.cumsum([closed - opened for _, _, opened, closed in blocks])
    return int(np.searchsorted(sizes, sizes[-1] * SPLIT_DELTAS_HERE)) if len(blocks) else 0


def _geometry_and_deltas(path: Path, res: str | None, geometry: str | Path | None, scale: float, text: str,
                         blocks: list[tuple[str, str, int, int]],
                         middle: int) -> tuple[Mesh, dict[tuple[str, str], np.ndarray] | None]:
    """In the child: the mesh, then the deltas of ``blocks[middle:]`` (None when they fail: read again here)."""
    mesh = _geometry(path, res, geometry, scale)
    try:
        lines_before = sum(text.count("\n", opened, closed) for _, _, opened, closed in blocks[:middle])
        return mesh, _convert_deltas(text, blocks[middle:], lines_before)
    except ReadError:
        return mesh, None


# --- pose files ---------------------------------------------------------------------------

#: Poser's default animation frame rate.
POSER_FPS = 30.0


def read_pose(path: str | Path, *, fps: float = POSER_FPS, scale: float = POSER_UNIT_METERS,
              text: str | None = None) -> "EulerTracks":
    """A PZ2 pose file (or gzipped ``.p2z``) as Euler tracks on canonical joint names.

    Each actor's ``rotateX/Y/Z`` channels become ``rx ry rz`` in its own rotation
    order (the channel order, applied twist first), ``translateX/Y/Z`` of the hip
    and BODY become ``tx ty tz`` in meters; keys ``k FRAME VALUE`` are at
    ``FRAME / fps`` seconds (a single key is a pose). Channels with different key
    frames are sampled linearly at the union of all key frames. Actors that are
    not movable canonical joints are skipped and reported.

    Every top-level block is read (real pose files carry a second
    ``{ version ... figure { } }`` block) and an actor's channels are merged by
    name across blocks, a later channel replacing an earlier one of the same
    kind. ``metadata["not_applied"]`` lists the actors none of whose rotate or
    translate channels became a track (props, controls, morph-only actors,
    joints without a canonical match), ``metadata["actors"]`` maps each applied
    actor to its canonical joint.
    """
    from ..canonical import MOVABLE_JOINT_NAMES, TRANSLATABLE_JOINT_NAMES
    from ..model.tracks import EulerTracks

    path = Path(path)
    tree = parse(read_text(path) if text is None else text, path, ignore=frozenset({"d"}))
    merged: dict[str, dict[str, Node]] = {}   # actor -> channel kind -> its last statement, in file order
    everything: list[str] = []
    for node in tree:
        if node.children is None or not node.args or not (node.key == "actor" or node.key.endswith("Prop")
                                                           or node.key in ("prop", "light", "camera")):
            continue
        name = _bare(node.args[0])
        everything.append(name)
        block = node.first("channels")
        if node.key != "actor" or block is None:
            continue
        kinds = merged.setdefault(name, {})
        for channel in block:
            if channel.children is not None:
                # a morph dial by its name (an actor has many targetGeom channels), other channels by kind
                key = f"targetGeom {channel.args[0]}" if channel.key == "targetGeom" and channel.args else channel.key
                kinds.pop(key, None)   # keep the file order of the latest definition
                kinds[key] = channel
    match = match_joint_names(list(merged))
    channels: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    orders: dict[str, str] = {}
    skipped: list[str] = []
    applied: dict[str, str] = {}
    morphs: list[str] = []
    for source, kinds in merged.items():
        joint = match.mapping.get(source)
        order = []
        for channel in kinds.values():
            kind = channel.key
            if kind == "targetGeom" and channel.args and channel.first("keys") is not None:
                # a morph dial (a face pose's expressions): the weight of the figure's blend shape actor.morph
                frames, values = _pose_keys(channel, path)
                if frames:
                    order_idx = np.argsort(frames, kind="stable")
                    channels[f"{SHAPE_PREFIX}{source}.{channel.args[0]}"] = (np.asarray(frames)[order_idx],
                                                                             np.asarray(values)[order_idx])
                    morphs.append(f"{source}.{channel.args[0]}")
                continue
            if kind not in ("rotateX", "rotateY", "rotateZ", "translateX", "translateY", "translateZ"):
                continue
            axis = kind[-1]
            if kind.startswith("rotate"):
                order.append(axis)
            column_channel = ("r" if kind.startswith("rotate") else "t") + axis.lower()
            allowed = MOVABLE_JOINT_NAMES if column_channel[0] == "r" else TRANSLATABLE_JOINT_NAMES
            if joint is None or joint not in allowed:
                skipped.append(f"{source}.{kind}")
                continue
            frames, values = _pose_keys(channel, path)
            if not frames:
                init = channel.first("initValue")
                frames, values = [0.0], [float(init.args[0]) if init is not None and init.args else 0.0]
            factor = scale if column_channel[0] == "t" else 1.0
            order_idx = np.argsort(frames, kind="stable")
            channels[f"{joint}.{column_channel}"] = (np.asarray(frames)[order_idx],
                                                     np.asarray(values)[order_idx] * factor)
            applied[source] = joint
        if joint is not None and len(order) == 3:
            orders[joint] = "".join(reversed(order))
    if not channels:
        raise ReadError("no rotate/translate channels of canonical joints (nor morph dials) in the pose file",
                        path=path)
    frames = np.unique(np.concatenate([f for f, _ in channels.values()]))
    columns = tuple(channels)
    values = np.stack([np.interp(frames, f, v) for f, v in channels.values()], axis=1)
    return EulerTracks(times=frames / fps, columns=columns, values=values, fps=fps, order="ZYX",
                       joint_orders={j: o for j, o in orders.items() if any(c.startswith(j + ".r") for c in columns)},
                       metadata={"source": str(path), "skipped": skipped, "actors": applied, "morphs": morphs,
                                 "not_applied": [n for n in dict.fromkeys(everything) if n not in applied
                                                 and not any(m.startswith(n + ".") for m in morphs)]})


def _pose_keys(channel: Node, path: Path) -> tuple[list[float], list[float]]:
    """A channel's ``k FRAME VALUE`` keys, in file order."""
    keys = channel.first("keys")
    frames, values = [], []
    for k in (keys.all("k") if keys is not None else []):
        if len(k.args) >= 2:
            try:
                frames.append(float(k.args[0]))
                values.append(float(k.args[1]))
            except ValueError:
                raise ReadError(f"key {' '.join(k.args)!r} is not 'k FRAME VALUE'", path=path,
                                where=f"line {k.line}") from None
    return frames, values


def pose_onto(skeleton: Skeleton, tracks: "EulerTracks") -> tuple["EulerTracks", dict[str, Any]]:
    """A pose read by :func:`read_pose` cut to the joints ``skeleton`` has, with what was left out.

    A pose saved from another figure (a Poser V3/V4 pose on PHF, or the reverse)
    applies to the joints both figures have. The report has ``applied`` (pose
    actor -> joint), ``not_applied`` (actors of the pose file that drive no joint
    of ``skeleton``: not canonical, not movable, or missing from the skeleton)
    and ``missing`` (the skeleton's movable joints the pose leaves at rest).

    Raises
    ------
    ValidationError
        When the pose drives none of the skeleton's joints.
    """
    from ..canonical import MOVABLE_JOINT_NAMES
    from ..errors import ValidationError
    from ..model.tracks import EulerTracks

    present = set(skeleton.names)
    keep = [i for i, c in enumerate(tracks.columns) if c.rpartition(".")[0] in present or c.startswith(SHAPE_PREFIX)]
    actors = dict(tracks.metadata.get("actors", {}))
    not_applied = list(tracks.metadata.get("not_applied", []))
    not_applied += [a for a, j in actors.items() if j not in present]
    applied = {a: j for a, j in actors.items() if j in present}
    if not keep:
        raise ValidationError(f"the pose drives none of the skeleton's joints (it has "
                              f"{', '.join(tracks.joints[:8])}{' ...' if len(tracks.joints) > 8 else ''})",
                              path=tracks.metadata.get("source"))
    columns = tuple(tracks.columns[i] for i in keep)
    cut = EulerTracks(times=tracks.times, columns=columns, values=np.asarray(tracks.values)[:, keep], fps=tracks.fps,
                      order=tracks.order, joint_orders={j: o for j, o in tracks.joint_orders.items() if j in present},
                      metadata=dict(tracks.metadata))
    orders, orientations = skeleton.metadata.get("rotation_orders"), skeleton.metadata.get("orientations")
    if orders is not None and orientations is not None:
        cut = _in_joint_frames(cut, skeleton.names, orders, orientations)
    driven = set(applied.values())
    missing = [n for n in skeleton.names if n in MOVABLE_JOINT_NAMES and n not in driven]
    return cut, {"applied": applied, "not_applied": not_applied, "missing": missing}


def _in_joint_frames(tracks: "EulerTracks", names: tuple[str, ...], orders: list[str],
                     orientations: list[list[float]]) -> "EulerTracks":
    """A Poser pose's rotations as the target figure turns its joints: in its channel order, about its axes.

    Poser applies a pose's ``rotateX/Y/Z`` values in the figure's own channel order (``orders[j]``,
    whatever order the pose file lists them in), about the joint's axes turned by its ``orientation``
    (degrees, the matrix ``O`` = the orientation in that order, local axes as columns). Our rest frames
    are the world's, so joint ``j`` turns by ``O @ R(values) @ O.T``: each rotated joint gets all three
    ``rx ry rz`` columns (degrees, in the figure's order), computed at the keys. Other columns are kept.
    """
    from ..model.tracks import EulerTracks
    from ..transforms import euler_to_matrix, matrix_to_euler

    index = {n: i for i, n in enumerate(names)}
    values = np.asarray(tracks.values)
    position = {c: i for i, c in enumerate(tracks.columns)}
    columns: list[str] = []
    out: list[np.ndarray] = []
    joint_orders = dict(tracks.joint_orders)
    done: set[str] = set()
    for k, column in enumerate(tracks.columns):
        joint, _, channel = column.rpartition(".")
        if channel not in ("rx", "ry", "rz") or joint not in index:
            columns.append(column)
            out.append(values[:, k])
            continue
        if joint in done:
            continue
        done.add(joint)
        angles = np.zeros((values.shape[0], 3))
        for axis, name in enumerate(("rx", "ry", "rz")):
            if f"{joint}.{name}" in position:
                angles[:, axis] = values[:, position[f"{joint}.{name}"]]
        order = orders[index[joint]]
        frame = euler_to_matrix(np.radians(np.asarray(orientations[index[joint]], dtype=np.float64)), order)
        turned = frame @ euler_to_matrix(np.radians(angles), order) @ frame.T
        degrees = np.degrees(np.unwrap(matrix_to_euler(turned, order), axis=0))
        columns += [f"{joint}.rx", f"{joint}.ry", f"{joint}.rz"]
        out += [degrees[:, 0], degrees[:, 1], degrees[:, 2]]
        joint_orders[joint] = order
    return EulerTracks(times=tracks.times, columns=tuple(columns), values=np.stack(out, axis=1), fps=tracks.fps,
                       order=tracks.order, joint_orders=joint_orders, metadata=dict(tracks.metadata))


# --- writing (the bundled fixture figure) ----------------------------------------------

#: Poser's rotate-channel order (application order, twist axis first) by body part, as in PHF.
POSER_CHANNEL_ORDERS = (
    (("Collar", "Shldr", "Hand", "Thumb", "Index", "Mid", "Ring", "Pinky"), "XYZ"),
    (("ForeArm",), "XZY"),
    (("Toe",), "ZYX"),
)


def poser_channel_order(name: str) -> str:
    """The rotate-channel order a Poser figure uses for a canonical part (``"YZX"`` for the spine and legs)."""
    for parts, order in POSER_CHANNEL_ORDERS:
        if any(p in name for p in parts):
            return order
    return "YZX"


def _channel(kind: str, name: str, body: list[str], indent: str) -> list[str]:
    out = [f"{indent}{kind} {name}", f"{indent}\t{{", f"{indent}\tname {name}", f"{indent}\tinitValue 0",
           f"{indent}\thidden 0", f"{indent}\tforceLimits 0", f"{indent}\tmin -100000", f"{indent}\tmax 100000",
           f"{indent}\ttrackingScale 1", f"{indent}\tkeys", f"{indent}\t\t{{", f"{indent}\t\tstatic 0",
           f"{indent}\t\tk 0 0", f"{indent}\t\t}}"]
    out += [f"{indent}\t{line}" for line in body]
    out.append(f"{indent}\t}}")
    return out


def cr2_text(asset: Asset, geometry: str, *, scale: float = POSER_UNIT_METERS,
             zones: dict[str, tuple[np.ndarray, np.ndarray]] | None = None) -> str:
    """A Poser 4-style CR2 for a skinned asset whose mesh groups are named after its joints.

    Parameters
    ----------
    asset : Asset
        Skeleton rooted at ``BODY``; positions in meters.
    geometry : str
        ``figureResFile`` value, e.g. ``":Runtime:Geometries:toolkit:humanoid.obj"``.
    scale : float
        Meters per Poser unit.
    zones : dict, optional
        Joint name -> (inner, outer) 4x4 ellipsoid matrices in meters (column vectors),
        written as ``sphereMatsRaw`` on the joint's own bend channels.
    """
    skel = asset.skeleton
    mesh = asset.meshes[0]
    heads = skel.rest_positions() / scale
    tails = np.asarray(skel.metadata.get("tails", skel.rest_positions())) / scale
    groups = set(mesh.group_names)
    t = "\t"
    lines = ["{", "", "version", f"{t}{{", f"{t}number 4.01", f"{t}}}", f"figureResFile {geometry}"]
    for name in skel.names:
        lines += [f"actor {name}:1", f"{t}{{"]
        if name in groups:
            lines += [f"{t}storageOffset 0 0 0", f"{t}geomHandlerGeom 13 {name}"]
        lines.append(f"{t}}}")
    lines.append(f"figureResFile {geometry}")
    for i, name in enumerate(skel.names):
        p = skel.parents[i]
        parent = "UNIVERSE" if p < 0 else f"{skel.names[p]}:1"
        lines += [f"actor {name}:1", f"{t}{{", f"{t}name {name}", f"{t}on", f"{t}bend 1", f"{t}parent {parent}",
                  f"{t}channels", f"{t}{t}{{"]
        if name != "BODY":
            order = poser_channel_order(name)
            twist, *bends = order
            for axis in reversed(order):  # own joint triplet: reverse order of the rotate channels
                kind = ("twist" if axis == twist else "joint") + axis
                body = [f"otherActor {skel.names[p]}:1" if p >= 0 else "otherActor NULL",
                        "center " + " ".join(f"{x:.6g}" for x in heads[i])]
                if zones and name in zones and axis != twist:
                    inner, outer = zones[name]
                    body.append("sphereMatsRaw")
                    for m in (inner, outer):
                        rows = m.T.copy()
                        rows[3, :3] /= scale
                        rows[:3, :3] /= scale
                        body += [" ".join(f"{x:.6g}" for x in row) for row in rows]
                        body.append("")
                lines += _channel(kind, kind.lower(), body, f"{t}{t}")
            for axis in order:
                lines += _channel(f"rotate{axis}", f"{axis.lower()}rot", [], f"{t}{t}")
        for axis in "XYZ":
            lines += _channel(f"translate{axis}", f"{axis.lower()}tran", [], f"{t}{t}")
        lines += [f"{t}{t}}}", f"{t}endPoint " + " ".join(f"{x:.6g}" for x in tails[i]),
                  f"{t}origin " + " ".join(f"{x:.6g}" for x in heads[i]), f"{t}orientation 0 0 0", f"{t}}}"]
    lines += ["figure", f"{t}{{", f"{t}name {asset.metadata.get('name', 'figure')}", f"{t}root BODY:1"]
    for i, name in enumerate(skel.names):
        p = skel.parents[i]
        if p >= 0:
            lines += [f"{t}addChild {name}:1", f"{t}{t}{skel.names[p]}:1"]
    for i, name in enumerate(skel.names):
        p = skel.parents[i]
        if p >= 0 and name in groups and skel.names[p] in groups:
            lines += [f"{t}weld {name}:1", f"{t}{t}{skel.names[p]}:1"]
    lines += [f"{t}}}", "}", ""]
    return "\r\n".join(lines)


register_format("poser", (".cr2", ".crz"), reader=read)
