"""The canonical 56-bone skeleton and the joint-name alias tables.

Both are data files under ``schemas/`` (``canonical-skeleton.json`` and
``aliases/*.json``); this module reads them once and answers questions about
them. Every imported rig is mapped onto this skeleton.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Sequence

from .errors import InternalError, ReadError

if TYPE_CHECKING:  # numpy and the model are imported where used: `toolkit skeleton` needs neither
    from .model import Skeleton


def schema_dir() -> Path:
    """The folder holding the JSON data files.

    ``$TOOLKIT_SCHEMAS`` overrides it; an installed package carries them as
    ``toolkit/_schemas``; a checkout (or an editable install) reads the
    top-level ``schemas/``, their one source.

    Example
    -------
    >>> (schema_dir() / "canonical-skeleton.json").is_file()
    True
    """
    override = os.environ.get("TOOLKIT_SCHEMAS")
    if override:
        return Path(override)
    here = Path(__file__).resolve().parent
    installed = here / "_schemas"
    return installed if installed.is_dir() else here.parent / "schemas"


def _load_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InternalError(f"internal error: the toolkit's data file cannot be read ({exc.strerror}); the "
                            f"installation is incomplete: reinstall toolkit, or point TOOLKIT_SCHEMAS at its "
                            f"schemas folder", path=path) from exc
    except json.JSONDecodeError as exc:
        raise ReadError(f"invalid JSON: {exc.msg}", path=path, where=f"line {exc.lineno}") from exc


def _xyz(values: Sequence[float]) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in values)
    return x, y, z


@dataclass(frozen=True)
class CanonicalJoint:
    """One joint of the canonical skeleton, as listed in ``canonical-skeleton.json``."""

    name: str
    parent: str | None
    movable: bool
    translation_channels: bool
    head: tuple[float, float, float]
    tail: tuple[float, float, float]


@lru_cache(maxsize=1)
def canonical_joints() -> tuple[CanonicalJoint, ...]:
    """The 56 canonical joints, parents first."""
    path = schema_dir() / "canonical-skeleton.json"
    doc = _load_json(path)
    joints = []
    seen: set[str] = set()
    for i, entry in enumerate(doc.get("joints", [])):
        try:
            joint = CanonicalJoint(name=entry["name"], parent=entry["parent"],
                                   movable=bool(entry["movable"]),
                                   translation_channels=bool(entry["translation_channels"]),
                                   head=_xyz(entry["head"]), tail=_xyz(entry["tail"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ReadError(f"malformed joint entry ({exc})", path=path, where=f"joints[{i}]") from exc
        if joint.parent is not None and joint.parent not in seen:
            raise ReadError(f"parent {joint.parent!r} is not listed before {joint.name!r}",
                            path=path, where=f"joints[{i}]")
        seen.add(joint.name)
        joints.append(joint)
    return tuple(joints)


#: Canonical joint names, parents first (56).
CANONICAL_JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in canonical_joints())
#: Joints with X, Y, Z rotation channels in track files (51).
MOVABLE_JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in canonical_joints() if j.movable)
#: Joints with translation channels in track files.
TRANSLATABLE_JOINT_NAMES: tuple[str, ...] = tuple(
    j.name for j in canonical_joints() if j.translation_channels)
#: Root of the canonical skeleton, and the pelvis that carries the body's motion.
ROOT_JOINT = "BODY"
PELVIS_JOINT = "hip"


def mirror_name(name: str) -> str:
    """The canonical joint on the other side (``lHand`` <-> ``rHand``, ``leftEye`` <-> ``rightEye``)."""
    if name.startswith("left"):
        return "right" + name[4:]
    if name.startswith("right"):
        return "left" + name[5:]
    if len(name) > 1 and name[0] in "lr" and name[1].isupper():
        return ("r" if name[0] == "l" else "l") + name[1:]
    return name


def side_of(name: str) -> str:
    """``"left"``, ``"right"`` or ``"center"`` for a canonical joint name."""
    mirrored = mirror_name(name)
    if mirrored == name:
        return "center"
    return "left" if name.startswith(("l", "left")) and not name.startswith("right") else "right"


@lru_cache(maxsize=1)
def canonical_skeleton() -> Skeleton:
    """The canonical skeleton in its rest (= bind) pose.

    Returns
    -------
    Skeleton
        56 joints, parents first; rest local transforms are pure translations
        (rest orientations are the world axes), meters, +Y up, facing +Z.
    """
    import numpy as np

    from .model import Skeleton

    joints = canonical_joints()
    names = [j.name for j in joints]
    parents = np.array([-1 if j.parent is None else names.index(j.parent) for j in joints])
    heads = np.array([j.head for j in joints])
    local = np.tile(np.eye(4), (len(joints), 1, 1))
    for i, p in enumerate(parents):
        local[i, :3, 3] = heads[i] - (heads[p] if p >= 0 else 0.0)
    tails = np.array([j.tail for j in joints])
    return Skeleton(names=tuple(names), parents=parents, rest_local=local,
                    metadata={"canonical": True, "tails": tails})


def bone_lengths() -> dict[str, float]:
    """Rest length of each canonical bone (head to tail), meters."""
    import numpy as np

    return {j.name: float(np.linalg.norm(np.subtract(j.tail, j.head))) for j in canonical_joints()}


@dataclass(frozen=True)
class AliasScheme:
    """Joint-name aliases of one naming scheme (one file in ``schemas/aliases/``)."""

    scheme: str
    description: str
    strip_prefixes: tuple[str, ...]
    #: alias -> canonical name, in file order (earlier aliases first).
    aliases: dict[str, str] = field(hash=False)

    def strip(self, name: str) -> str:
        """``name`` without the scheme's namespace prefix (``mixamorig:Hips`` -> ``Hips``)."""
        for prefix in self.strip_prefixes:
            if name.startswith(prefix):
                return name[len(prefix):]
        return name


@lru_cache(maxsize=1)
def alias_schemes() -> tuple[AliasScheme, ...]:
    """All alias tables, sorted by scheme name."""
    schemes = []
    valid = set(CANONICAL_JOINT_NAMES)
    for path in sorted((schema_dir() / "aliases").glob("*.json")):
        if path.name.endswith(".schema.json"):
            continue
        doc = _load_json(path)
        table: dict[str, str] = {}
        for canonical, names in doc.get("joints", {}).items():
            if canonical not in valid:
                raise ReadError(f"{canonical!r} is not a canonical joint", path=path,
                                where=f"joints.{canonical}")
            for alias in names:
                table.setdefault(alias, canonical)
        schemes.append(AliasScheme(scheme=doc["scheme"], description=doc.get("description", ""),
                                   strip_prefixes=tuple(doc.get("strip_prefixes", [])),
                                   aliases=table))
    return tuple(schemes)


def aliases_of(canonical: str) -> dict[str, list[str]]:
    """Aliases of one canonical joint, per scheme: ``{"mixamo": ["Hips"], ...}``."""
    return {s.scheme: [a for a, c in s.aliases.items() if c == canonical]
            for s in alias_schemes() if canonical in s.aliases.values()}


@dataclass(frozen=True)
class NameMatch:
    """How a rig's joint names map onto the canonical skeleton.

    Attributes
    ----------
    scheme : str
        The alias scheme that matched best (``"canonical"`` when the names
        are already canonical).
    mapping : dict
        Source name -> canonical name, for the matched joints.
    unmatched : tuple of str
        Source names with no canonical counterpart (extras).
    missing : tuple of str
        Canonical names no source joint maps to.
    """

    scheme: str
    mapping: dict[str, str]
    unmatched: tuple[str, ...]
    missing: tuple[str, ...]


def _match_with(names: Sequence[str], scheme: AliasScheme | None) -> dict[str, str]:
    canonical = {n: n for n in CANONICAL_JOINT_NAMES}
    lower_canonical = {n.lower(): n for n in CANONICAL_JOINT_NAMES}
    table = {} if scheme is None else scheme.aliases
    lower_table = {a.lower(): c for a, c in reversed(list(table.items()))}
    order_of = {a: i for i, a in enumerate(table)}
    order_of.update({a.lower(): i for a, i in reversed(list(order_of.items()))})
    mapping: dict[str, str] = {}
    taken: set[str] = set()
    # Exact matches first (canonical names, then aliases in file order), then case-insensitive.
    candidates: list[tuple[int, str, str]] = []
    for source in names:
        bare = scheme.strip(source) if scheme else source
        for rank, lookup, key in ((0, canonical, bare), (1, table, bare),
                                  (2, lower_canonical, bare.lower()), (3, lower_table, bare.lower())):
            if key in lookup:
                order = order_of.get(key, 0) if rank in (1, 3) else 0
                candidates.append((rank * 10000 + order, source, lookup[key]))
                break
    for _, source, target in sorted(candidates, key=lambda c: c[0]):
        if source not in mapping and target not in taken:
            mapping[source] = target
            taken.add(target)
    return mapping


def match_joint_names(names: Iterable[str]) -> NameMatch:
    """Map a rig's joint names onto the canonical skeleton through the alias tables.

    The scheme that maps the most names wins; within it each canonical joint
    takes at most one source joint (exact before case-insensitive, earlier
    aliases before later ones).

    Parameters
    ----------
    names : iterable of str
        Joint names of the source rig.

    Returns
    -------
    NameMatch
    """
    names = list(names)
    best_scheme, best = "canonical", _match_with(names, None)
    for scheme in alias_schemes():
        mapping = _match_with(names, scheme)
        if len(mapping) > len(best):
            best_scheme, best = scheme.scheme, mapping
    mapped = set(best.values())
    return NameMatch(scheme=best_scheme, mapping=best,
                     unmatched=tuple(n for n in names if n not in best),
                     missing=tuple(n for n in CANONICAL_JOINT_NAMES if n not in mapped))


#: Minimum number of joints that must map onto canonical names for a rig to count as a human.
MIN_CANONICAL_MATCHES = 20


def suggest_joint_names(name: str, choices: Sequence[str] = CANONICAL_JOINT_NAMES,
                        count: int = 3) -> list[str]:
    """The valid names closest to a misspelled one, for error messages."""
    import difflib  # only to suggest names

    by_lower = {c.lower(): c for c in choices}
    return [by_lower[m] for m in difflib.get_close_matches(name.lower(), list(by_lower), n=count,
                                                           cutoff=0.5)]
