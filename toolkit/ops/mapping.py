"""Map a rig's joints onto the canonical skeleton from the skeleton itself, with names as evidence.

Names alone mis-map common rigs: ``LeftShoulder`` is the collar in CMU and
Mixamo files but the upper arm in MocapBank ones; ``Spine1`` is the chest in
one rig and the abdomen in another. So the mapping is decided in three steps:

1. **Topology**: the two legs end at the two lowest leaves whose branch point
   is high in the body; the head at the highest remaining leaf; the pelvis is
   where legs and spine meet; the arms are the two longest subtrees hanging
   from the spine (out or hanging down), each ending at the joint farthest
   along its bones; the hand is where the fingers branch.
2. **Geometry** (rest pose): left and right by side of the body (its side axis
   between the hip joints; the facing taken from the toes, ankle to toe, else
   from the names, else +Z); along each chain
   the joints are labeled by position: the elbow lies about halfway between
   shoulder and wrist (the forearm is 0.47 of the shoulder-wrist distance on
   the canonical skeleton), the knee halfway between hip and ankle, the
   ankle where the leg stops being vertical, the chest where the arms branch.
3. **Names** (every alias table in ``schemas/aliases``) break near ties and
   label what geometry cannot (fingers, eyes, extra spine joints); a joint
   off the chains takes its name's label only when that is consistent with
   the hierarchy (a finger under the hand of its side).

Every joint's evidence is kept; names that contradict the skeleton, and
canonical limb chains left unmapped, are reported as warnings.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

import numpy as np

from ..canonical import (CANONICAL_JOINT_NAMES, MIN_CANONICAL_MATCHES, alias_schemes, canonical_joints,
                         match_joint_names,
                         side_of, suggest_joint_names)
from ..errors import UsageError
from ..model import Skeleton

#: Canonical chains a human rig must have; a missing one is a warning (an error under --strict).
LIMB_CHAINS: dict[str, tuple[str, ...]] = {
    "spine": ("hip", "chest", "neck", "head"),
    "left arm": ("lShldr", "lForeArm", "lHand"),
    "right arm": ("rShldr", "rForeArm", "rHand"),
    "left leg": ("lThigh", "lShin", "lFoot"),
    "right leg": ("rThigh", "rShin", "rFoot"),
}
#: Score given to a label that one of the joint's names proposes (geometry costs are about 1 per
#: 25 % off the canonical proportions, so names settle near ties but never overrule clear geometry).
NAME_BONUS = 0.4
#: Longest spine, arm or leg chain (joints) taken for a human's.
MAX_CHAIN = 14
#: Forearm length over shoulder-to-wrist distance on the canonical skeleton (0.26 / 0.55).
FOREARM_RATIO = 0.47
#: Shin over hip-to-ankle drop on the canonical skeleton (0.42 / 0.84).
SHIN_RATIO = 0.5


@dataclass(frozen=True)
class MappingIssue:
    """One finding of the mapping: ``severity`` is ``"warning"`` or ``"info"``."""

    severity: str
    kind: str
    message: str

    def as_dict(self) -> dict:
        return {"severity": self.severity, "kind": self.kind, "message": self.message}


@dataclass(frozen=True)
class JointMapping:
    """A rig's joints mapped onto the canonical skeleton.

    Attributes
    ----------
    mapping : dict
        Source joint name -> canonical joint name.
    evidence : dict
        Source joint name -> reasons for its label (topology, geometry, names, override).
    issues : tuple of MappingIssue
        Contradicting names, ambiguous names resolved, unmapped chains, facing.
    scheme : str
        The alias table that matches most names (``"canonical"``, ``"cmu"``, ...).
    structural : bool
        Whether the skeleton's topology was recognized as a human (else names only).
    unmapped_chains : tuple of str
        Keys of :data:`LIMB_CHAINS` with a joint missing.
    names_agreeing : int
        Mapped joints whose name (in some alias table) says the same label.
    """

    mapping: dict[str, str]
    evidence: dict[str, list[str]] = field(default_factory=dict)
    issues: tuple[MappingIssue, ...] = ()
    scheme: str = "canonical"
    structural: bool = False
    unmapped_chains: tuple[str, ...] = ()
    #: How many mapped joints have a name that says the same.
    names_agreeing: int = 0

    @property
    def warnings(self) -> list[str]:
        """Messages of the warnings (contradictions, unmapped chains)."""
        return [i.message for i in self.issues if i.severity == "warning"]

    def as_dict(self) -> dict:
        return {"scheme": self.scheme, "structural": self.structural, "mapped": len(self.mapping),
                "mapping": dict(self.mapping), "evidence": {k: list(v) for k, v in self.evidence.items()},
                "issues": [i.as_dict() for i in self.issues], "unmapped_chains": list(self.unmapped_chains)}


# ----------------------------------------------------------------------------------------------
# Names as evidence


def name_proposals(names: Sequence[str]) -> tuple[str, list[dict[str, list[str]]]]:
    """Per joint, the canonical labels its name has in the alias tables: ``{label: [schemes]}``.

    Returns the best-matching scheme (most names) and one dict per joint.
    """
    best = match_joint_names(names).scheme
    canonical = {n: n for n in CANONICAL_JOINT_NAMES}
    lower_canonical = {n.lower(): n for n in CANONICAL_JOINT_NAMES}
    proposals: list[dict[str, list[str]]] = [{} for _ in names]
    tables = [("canonical", canonical, lower_canonical, None)]
    for scheme in alias_schemes():
        lower = {a.lower(): c for a, c in reversed(list(scheme.aliases.items()))}
        tables.append((scheme.scheme, scheme.aliases, lower, scheme))
    for i, name in enumerate(names):
        for label, table, lower, scheme in tables:
            bare = scheme.strip(name) if scheme else name
            target = table.get(bare)
            if target is None and label == best:  # case-insensitive only in the rig's own scheme
                target = lower.get(bare.lower())
            if target is not None:
                proposals[i].setdefault(target, []).append(label)
    return best, proposals


# ----------------------------------------------------------------------------------------------
# Topology and geometry


class _Tree:
    def __init__(self, skeleton: Skeleton) -> None:
        self.parents = np.asarray(skeleton.parents)
        self.count = len(self.parents)
        self.pos = skeleton.rest_positions()
        self.children: list[list[int]] = [[] for _ in range(self.count)]
        for i, p in enumerate(self.parents):
            if p >= 0:
                self.children[p].append(i)
        self.leaves = [i for i in range(self.count) if not self.children[i]]
        # Depth of every joint in one pass (the skeleton is parents first): sorting by it must not walk
        # each joint's path to the root (quadratic for a long chain).
        self.depth = np.zeros(self.count, dtype=np.int64)
        for i, p in enumerate(self.parents):
            if p >= 0:
                self.depth[i] = self.depth[p] + 1

    def path_to_root(self, j: int) -> list[int]:
        out = []
        while j >= 0:
            out.append(j)
            j = int(self.parents[j])
        return out

    def path(self, top: int, bottom: int) -> list[int]:
        """Joints from ``top`` (excluded) down to ``bottom`` (included); empty if not a descendant."""
        up = self.path_to_root(bottom)
        if top not in up:
            return []
        return list(reversed(up[:up.index(top)]))

    def lca(self, *joints: int) -> int:
        common = None
        for j in joints:
            chain = self.path_to_root(j)
            common = chain if common is None else [k for k in common if k in set(chain)]
        return common[0]

    def subtree(self, j: int) -> list[int]:
        out, stack = [], [j]
        while stack:
            k = stack.pop()
            out.append(k)
            stack.extend(self.children[k])
        return out


@dataclass
class _Structure:
    pelvis: int
    root_path: list[int]  # root .. pelvis
    spine: list[int]  # below the head leaf up from the pelvis (pelvis excluded)
    arm_branch: int
    arms: dict[str, list[int]]  # side -> chain from the branch (excluded) to the hand (included)
    hands: dict[str, int]
    legs: dict[str, list[int]]  # side -> chain from the pelvis (excluded) to the lowest leaf
    leg_length: float
    floor: float
    facing: str
    notes: list[str]
    left: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))  # unit, horizontal


def _horizontal(v: np.ndarray) -> np.ndarray:
    return np.asarray(v, dtype=float) * np.array([1.0, 0.0, 1.0])


def _find_structure(tree: _Tree, proposals: list[dict[str, list[str]]]) -> _Structure | None:
    pos = tree.pos
    if tree.count < 8 or not np.all(np.isfinite(pos)):
        return None
    height = float(np.ptp(pos[:, 1]))
    if height <= 1e-9:
        return None
    leaves = tree.leaves
    by_height = sorted(leaves, key=lambda j: pos[j, 1])
    foot_a = by_height[0]
    foot_b = next((j for j in by_height[1:]
                   if pos[tree.lca(foot_a, j), 1] - pos[foot_a, 1] > 0.3 * height), None)
    if foot_b is None:
        return None
    legs_top = tree.lca(foot_a, foot_b)
    leg_sets = set(tree.path(legs_top, foot_a)) | set(tree.path(legs_top, foot_b))
    rest = [j for j in leaves if j not in leg_sets and j not in (foot_a, foot_b)]
    head_leaf = max(rest, key=lambda j: pos[j, 1], default=None)
    if head_leaf is None or pos[head_leaf, 1] <= pos[legs_top, 1]:
        return None
    pelvis = tree.lca(foot_a, foot_b, head_leaf)
    spine = tree.path(pelvis, head_leaf)
    if len(spine) < 2:
        return None
    on_spine = set(spine) | {pelvis}
    # Subtrees hanging from the spine (not the legs' and not the spine's own continuation).
    hanging = []
    for s in spine[:-1]:
        for c in tree.children[s]:
            if c in on_spine:
                continue
            joints = tree.subtree(c)
            # How far the subtree reaches from the spine, in 3D: arms hanging down (the Biovision example,
            # Bandai-Namco, MakeHuman's BVH rigs) reach little sideways but are still the two longest.
            reach = float(np.max(np.linalg.norm(pos[joints] - pos[s], axis=1)))
            hanging.append((reach, s, c, joints))
    hanging.sort(key=lambda h: -h[0])
    leg_length = float(pos[pelvis, 1] - min(pos[foot_a, 1], pos[foot_b, 1]))
    if len(hanging) < 2 or leg_length <= 1e-9 or hanging[1][0] < 0.2 * leg_length:
        return None
    arms_found = hanging[:2]
    notes: list[str] = []
    # Facing: toes point forward; else the names' sides; else +Z.
    # The body's side axis from the tops of the legs (the hip joints), not the feet: in a stride
    # (a walk's or run's frame used as the rest) the feet lie apart along the facing, not across it.
    lateral = _horizontal(pos[foot_a] - pos[foot_b])
    leg_a, leg_b = tree.path(legs_top, foot_a), tree.path(legs_top, foot_b)
    for a, b in zip(leg_a[1:], leg_b[1:]):
        across = _horizontal(pos[a] - pos[b])
        if np.linalg.norm(across) > 0.05 * leg_length:
            lateral = across
            break
    if np.linalg.norm(lateral) < 1e-9:
        lateral = _horizontal(pos[arms_found[0][3]].mean(axis=0) - pos[arms_found[1][3]].mean(axis=0))
    if np.linalg.norm(lateral) < 1e-9:
        return None
    lateral /= np.linalg.norm(lateral)
    forward = np.cross(lateral, [0.0, 1.0, 0.0])  # a unit horizontal vector perpendicular to the legs
    toe_reach = 0.0
    foot_reach = 0.0  # along each leg's last bone (ankle to toe): forward however the knee bends
    for foot in (foot_a, foot_b):
        chain = tree.path(legs_top, foot)
        knee_level = pos[chain[0], 1] - 0.5 * (pos[chain[0], 1] - pos[foot, 1])
        upper = [j for j in chain if pos[j, 1] >= knee_level] or chain[:1]
        toe_reach += float(np.dot(pos[foot] - pos[upper[-1]], forward))
        if len(chain) >= 4:  # thigh, knee, ankle, toe at least: the last bone is the foot's
            foot_reach += float(np.dot(pos[chain[-1]] - pos[chain[-2]], forward))
    if abs(foot_reach) > 0.02 * leg_length:
        # A frame of a clip used as the rest (a stride, knees bent) can have its toes behind the knees.
        facing_sign, facing = np.sign(foot_reach), "toes"
    elif abs(toe_reach) > 0.06 * leg_length:
        facing_sign, facing = np.sign(toe_reach), "toes"
    else:
        vote = 0.0
        for foot in (foot_a, foot_b):
            sides = {side_of(label) for j in tree.path(legs_top, foot) for label in proposals[j]} - {"center"}
            if len(sides) == 1:
                geometric_left = np.dot(pos[foot] - pos[pelvis], np.cross([0.0, 1.0, 0.0], forward)) > 0
                vote += 1.0 if (sides == {"left"}) == geometric_left else -1.0
        if vote != 0:
            facing_sign, facing = np.sign(vote), "names"
        else:
            facing_sign = 1.0 if forward[2] >= 0 else -1.0
            facing = "assumed +Z"
            notes.append("facing: no toes and no side in the names; assumed +Z")
    forward = forward * facing_sign
    left = np.cross([0.0, 1.0, 0.0], forward)
    legs, arms, hands = {}, {}, {}
    for foot in (foot_a, foot_b):
        side = "left" if np.dot(pos[foot] - pos[pelvis], left) > 0 else "right"
        legs[side] = tree.path(pelvis, foot)
    if set(legs) != {"left", "right"}:
        return None
    arm_branch = tree.lca(arms_found[0][1], arms_found[1][1])
    for reach, s, c, joints in arms_found:
        centroid = pos[joints].mean(axis=0)
        side = "left" if np.dot(centroid - pos[s], left) > 0 else "right"
        # The arm's end: the joint farthest along the bones (not in a straight line: an arm hanging
        # down beside the chest has its shoulder farther from the spine joint than its hand).
        along = {c: float(np.linalg.norm(pos[c] - pos[s]))}
        for j in joints[1:]:  # parents first
            along[j] = along[int(tree.parents[j])] + float(np.linalg.norm(pos[j] - pos[tree.parents[j]]))
        far = max(joints, key=lambda j: along[j])
        main = [c] + tree.path(c, far)
        branching = [j for j in main[1:] if len(tree.children[j]) >= 2]
        if branching:
            hand = branching[-1]
        else:
            hand = main[-1]
            if len(main) > 2 and np.linalg.norm(pos[main[-1]] - pos[main[-2]]) < 0.2 * np.linalg.norm(
                    pos[main[-1]] - pos[c]):
                hand = main[-2]  # a short end bone (fingertip marker) past the wrist
        arms[side] = tree.path(arm_branch, hand)
        hands[side] = hand
    if set(arms) != {"left", "right"}:
        return None
    if max(len(c) for c in (*legs.values(), *arms.values(), spine)) > MAX_CHAIN:
        return None  # not a human's chain lengths (and too many orderings to score)
    floor = float(pos[[j for chain in legs.values() for j in chain], 1].min())
    root_path = list(reversed(tree.path_to_root(pelvis)))
    notes.append(f"facing from {facing}")
    return _Structure(pelvis=pelvis, root_path=root_path, spine=spine, arm_branch=arm_branch, arms=arms,
                      hands=hands, legs=legs, leg_length=leg_length, floor=floor, facing=facing, notes=notes,
                      left=left)


# ----------------------------------------------------------------------------------------------
# Labeling a chain: every ordered assignment, scored by geometry and names


def _lead_in_cost(lead: int | None, first: int) -> float:
    """The cost of the optional joint between the spine and a limb's first bone (collar, buttock), at
    chain position ``lead``, for the limb starting at ``first``: it must come before, best right before;
    without one, a limb that does not start the chain costs 0.3."""
    if lead is None:
        return 0.3 if first > 0 else 0.0
    return np.inf if lead >= first else 0.2 * (first - 1 - lead)


def _assign(chain: Sequence[int], labels: Sequence[str], optional: set[str], cost, proposals
            ) -> tuple[dict[str, int], float]:
    """The best order-preserving assignment of ``labels`` to joints of ``chain`` (optional ones may be skipped)."""
    best: tuple[float, dict[str, int]] = (np.inf, {})
    n = len(chain)
    required = [lab for lab in labels if lab not in optional]
    for k in range(len(required), len(labels) + 1):
        for used in itertools.combinations(labels, k):
            if any(r not in used for r in required):
                continue
            for idx in itertools.combinations(range(n), k):
                assignment = dict(zip(used, idx))
                c = cost(assignment)
                if not np.isfinite(c):
                    continue
                c -= NAME_BONUS * sum(1 for lab, i in assignment.items() if lab in proposals[chain[i]])
                if c < best[0] - 1e-12:
                    best = (c, assignment)
    return {lab: chain[i] for lab, i in best[1].items()}, best[0]


def _label_structure(tree: _Tree, st: _Structure, proposals) -> dict[int, tuple[str, str]]:
    """Joint index -> (canonical label, geometric evidence)."""
    pos, L = tree.pos, st.leg_length
    out: dict[int, tuple[str, str]] = {}

    # Root path: the pelvis where legs and spine meet (names may pick an ancestor, as Biped's Pelvis).
    root_path = st.root_path
    last = len(root_path) - 1

    def root_cost(a):
        c = 0.3 * (last - a["hip"])
        if "BODY" in a:
            c += 0.0 if a["BODY"] == 0 else 0.5
        elif a["hip"] > 0:
            c += 0.2
        return c

    chosen, _ = _assign(root_path, ["BODY", "hip"], {"BODY"}, root_cost, proposals)
    hip = chosen["hip"]
    out[hip] = ("hip", "topology: where the legs and the spine meet" if hip == st.pelvis
                else "topology: on the root path above the leg branch (names)")
    if "BODY" in chosen:
        out[chosen["BODY"]] = ("BODY", "topology: root above the pelvis")

    # Spine: from the chosen hip up to the head leaf.
    spine = tree.path(hip, root_path[-1]) + st.spine if hip != st.pelvis else st.spine
    b = spine.index(st.arm_branch) if st.arm_branch in spine else None
    if b is not None:
        # The head is the top of the spine, unless that is an end marker: a long bone up from the head
        # (Mixamo's HeadTop_End, Biped's HeadNub) or one that is not vertical (an eye, the jaw).
        top = len(spine) - 1
        bone = pos[spine[top]] - pos[spine[top - 1]]
        if top - 1 > b and (bone[1] >= 0.12 * L or np.linalg.norm(_horizontal(bone)) > 0.5 * abs(bone[1])):
            top -= 1
        # A face rig above the head (MakeHuman's: the highest leaf is an eye muscle, three joints up):
        # the head is where the spine first branches above the neck (jaw, eyes, face bones).
        top = next((i for i in range(b + 2, top) if len(tree.children[spine[i]]) >= 2), top)

        def spine_cost(a):
            ch, ne, he = a["chest"], a["neck"], a["head"]
            if not ch < ne < he or ch > b:
                return np.inf
            c = 0.3 * (b - ch)
            c += 0.0 if ne == b + 1 else (0.3 if ne == b else 0.3 + 0.3 * abs(ne - b - 1))
            c += 0.0 if he == top else 0.3 + 0.2 * abs(he - top)
            if "abdomen" in a:
                c += 0.2 * a["abdomen"]
            elif ch > 0:
                c += 0.3
            return c

        chosen, _ = _assign(spine, ["abdomen", "chest", "neck", "head"], {"abdomen"}, spine_cost, proposals)
        why = {"abdomen": "topology: first joint above the pelvis", "chest": "topology: where the arms branch",
               "neck": "topology: first joint above the arm branch",
               "head": "geometry: top of the spine (below any end marker)"}
        for lab, j in chosen.items():
            out[j] = (lab, why[lab] if lab != "chest" or j == st.arm_branch else "topology: below the arm branch")

    # Arms: shoulder and elbow by position between the arm's root and the wrist.
    for side, chain in st.arms.items():
        s = side[0]
        hand = st.hands[side]

        def arm_cost(a, chain=chain, hand=hand):
            sh, el, ha = a[f"{s}Shldr"], a[f"{s}ForeArm"], a[f"{s}Hand"]
            if not sh < el < ha:
                return np.inf
            d_s = np.linalg.norm(pos[chain[sh]] - pos[chain[ha]])
            d_e = np.linalg.norm(pos[chain[el]] - pos[chain[ha]])
            if d_s <= 1e-9 or d_e <= 1e-9 or np.linalg.norm(pos[chain[sh]] - pos[chain[el]]) <= 1e-9:
                return np.inf
            c = 4.0 * abs(d_e / d_s - FOREARM_RATIO) + abs(d_s / L - 0.576)
            c += 0.0 if chain[ha] == hand else 0.3
            return c + _lead_in_cost(a.get(f"{s}Collar"), sh)

        labels = [f"{s}Collar", f"{s}Shldr", f"{s}ForeArm", f"{s}Hand"]
        chosen, _ = _assign(chain, labels, {labels[0]}, arm_cost, proposals)
        why = {"Collar": "topology: between the spine and the shoulder",
               "Shldr": "geometry: shoulder, the wrist 0.47 of its distance from the elbow",
               "ForeArm": "geometry: elbow, about halfway from shoulder to wrist",
               "Hand": "topology: where the fingers branch"}
        for lab, j in chosen.items():
            out[j] = (lab, f"{why[lab[1:]]}; {side} by side of the body")

    # Legs: knee halfway, the ankle where the leg stops being vertical, the toe forward of it.
    for side, chain in st.legs.items():
        s = side[0]

        def leg_cost(a, chain=chain):
            th, sh, ft = a[f"{s}Thigh"], a[f"{s}Shin"], a[f"{s}Foot"]
            if not th < sh < ft:
                return np.inf
            yt, yk, yf = pos[chain[th], 1], pos[chain[sh], 1], pos[chain[ft], 1]
            drop = yt - yf
            if drop <= 1e-9:
                return np.inf
            c = 4.0 * abs((yt - yk) / drop - SHIN_RATIO)
            c += np.linalg.norm(_horizontal(pos[chain[ft]] - pos[chain[sh]])) / max(yk - yf, 1e-9)
            c += 2.0 * abs((yf - st.floor) / L - 0.05)
            c += abs(drop / L - 0.88)
            # The hip joint sits off the midline; a joint on it is the pelvis's (MakeHuman's pelvis.L/R,
            # a bone from the pelvis centre out to the hip joint): a buttock at most.
            if abs(float(np.dot(pos[chain[th]] - pos[st.pelvis], st.left))) < 0.03 * L:
                c += 0.3
            c += _lead_in_cost(a.get(f"{s}Buttock"), th)
            toe = a.get(f"{s}Toe")
            if toe is not None:
                if toe <= ft:
                    return np.inf
                d = pos[chain[toe]] - pos[chain[ft]]
                if np.linalg.norm(_horizontal(d)) < abs(d[1]):
                    c += 1.0
                c += 0.2 * (toe - ft - 1)
            elif ft + 1 < len(chain) and np.linalg.norm(pos[chain[ft + 1]] - pos[chain[ft]]) > 1e-9:
                c += 0.3
            return c

        labels = [f"{s}Buttock", f"{s}Thigh", f"{s}Shin", f"{s}Foot", f"{s}Toe"]
        chosen, _ = _assign(chain, labels, {labels[0], labels[4]}, leg_cost, proposals)
        why = {"Buttock": "topology: between the pelvis and the hip joint",
               "Thigh": "geometry: hip joint, top of the leg", "Shin": "geometry: knee, halfway down the leg",
               "Foot": "geometry: ankle, where the leg stops going down", "Toe": "geometry: forward of the ankle"}
        for lab, j in chosen.items():
            out[j] = (lab, f"{why[lab[1:]]}; {side} by side of the body")
    return out


def _canonical_ancestors() -> dict[str, set[str]]:
    parent = {j.name: j.parent for j in canonical_joints()}
    out = {}
    for name in parent:
        chain, p = set(), parent[name]
        while p is not None:
            chain.add(p)
            p = parent[p]
        out[name] = chain
    return out


def map_skeleton(skeleton: Skeleton, overrides: Mapping[str, str | None] | None = None) -> JointMapping:
    """Map ``skeleton``'s joints onto the canonical skeleton from topology, rest geometry and names.

    Parameters
    ----------
    skeleton : Skeleton
        Any rig (meters or file units: only proportions matter), +Y up.
    overrides : mapping, optional
        Source joint name -> canonical name (or ``None`` to leave a joint
        unmapped), applied over the automatic mapping (``--map FILE``).

    Returns
    -------
    JointMapping
    """
    names = list(skeleton.names)
    tree = _Tree(skeleton)
    scheme, proposals = name_proposals(names)
    with np.errstate(all="ignore"):  # hostile rest poses (huge offsets) mean no structure, not warnings
        structure = _find_structure(tree, proposals)
    issues: list[MappingIssue] = []
    evidence: dict[str, list[str]] = {}
    labels: dict[int, str] = {}
    if structure is not None:
        with np.errstate(all="ignore"):
            labeled = _label_structure(tree, structure, proposals)
        for j, (label, why) in labeled.items():
            labels[j] = label
            evidence[names[j]] = [why]
        for note in structure.notes:
            issues.append(MappingIssue("info", "facing", note))
    else:
        by_name = match_joint_names(names).mapping
        human = sum(1 for lab in by_name.values() if any(lab in chain for chain in LIMB_CHAINS.values())) >= 8
        # A rig named as a human whose skeleton does not stand as one (Z up, lying, arms down) is
        # mapped by its names, but not silently.
        issues.append(MappingIssue("warning" if human else "info", "structure",
                                   "the skeleton's topology and rest pose are not a standing human's (+Y up, "
                                   "legs below, two arms): mapped by names only"))
        for name, lab in by_name.items():
            labels[names.index(name)] = lab
            evidence[name] = [f"name: {scheme}"]
    # Names: label joints the structure left open, when consistent with the hierarchy.
    ancestors = _canonical_ancestors()
    taken = {lab: j for j, lab in labels.items()}
    structural = set(labels)
    order = sorted(range(len(names)), key=lambda j: int(tree.depth[j]))
    for j in order:
        if j in labels or not proposals[j]:
            continue
        options = sorted(proposals[j], key=lambda lab: (scheme not in proposals[j][lab], -len(proposals[j][lab])))
        for lab in options:
            if lab in taken:
                continue
            mapped_up = next((labels[k] for k in tree.path_to_root(j)[1:] if k in structural), None)
            if structure is not None and (mapped_up is None or mapped_up not in ancestors[lab]):
                continue
            labels[j], taken[lab] = lab, j
            evidence[names[j]] = [f"name: {', '.join(proposals[j][lab])}" +
                                  ("" if structure is None else f"; topology: under {mapped_up}")]
            break
    # Name evidence on structurally labeled joints: agreement, ambiguity, contradiction.
    for j, name in enumerate(names):
        props = proposals[j]
        if not props:
            continue
        label = labels.get(j)
        if label is not None and label in props:
            if j in labels and evidence.get(name, [""])[0].startswith("name:"):
                continue
            evidence[name].append(f"name agrees: {', '.join(props[label])}")
            if len(props) > 1:
                others = "; ".join(f"{lab} in {', '.join(s)}" for lab, s in props.items() if lab != label)
                issues.append(MappingIssue("info", "ambiguous name",
                                           f"{name!r} is {label} by the skeleton (names also say {others})"))
            continue
        if structure is None:
            continue
        said = next((lab for lab, schemes in props.items() if scheme in schemes), None)
        if said is None or said == label:
            continue  # only the names of the rig's own scheme can contradict the skeleton
        holder = taken.get(said)
        if holder is not None and scheme in proposals[holder].get(said, ()):
            continue  # the scheme lists both as candidates (Spine2 before Spine1): the skeleton chose
        if label is None and holder is None:
            continue  # e.g. a finger name under a joint geometry did not reach: left as an extra joint
        if label is None and holder is not None and said in ("abdomen", "chest") and (
                holder in tree.path_to_root(j) or j in tree.path_to_root(holder)):
            # A spine subdivision the scheme's name puts at the chest (HumanIK's Spine1 and Spine2
            # when the arms branch at Spine3): the skeleton's chest is above or below it on the spine.
            issues.append(MappingIssue("info", "ambiguous name",
                                       f"{name!r} is named as {said} ({scheme}); the skeleton's {said} is "
                                       f"{names[holder]}, so it is kept as an extra spine joint"))
            continue
        what = f"is {label}" if label else "is left unmapped"
        by = f" ({names[holder]} is {said})" if holder is not None else ""
        issues.append(MappingIssue("warning", "contradiction",
                                   f"joint {name!r} is named as {said} ({scheme}) but the skeleton's "
                                   f"geometry says it {what}{by}"))
        if label is not None:
            evidence[name].append(f"name contradicts: {said} ({scheme})")
    mapping = {names[j]: lab for j, lab in sorted(labels.items())}
    if overrides:
        mapping, evidence = _apply_overrides(names, mapping, evidence, overrides, issues)
    mapped = set(mapping.values())
    unmapped = tuple(chain for chain, needed in LIMB_CHAINS.items() if any(n not in mapped for n in needed))
    for chain in unmapped:
        missing = [n for n in LIMB_CHAINS[chain] if n not in mapped]
        issues.append(MappingIssue("warning", "unmapped chain",
                                   f"canonical {chain} chain is not mapped ({', '.join(missing)} missing)"))
    index = {n: j for j, n in enumerate(names)}
    agreed = sum(1 for n, lab in mapping.items() if lab in proposals[index[n]])
    return JointMapping(mapping=mapping, evidence=evidence, issues=tuple(issues), scheme=scheme,
                        structural=structure is not None, unmapped_chains=unmapped, names_agreeing=agreed)


def _apply_overrides(names, mapping, evidence, overrides, issues):
    known = set(names)
    valid = set(CANONICAL_JOINT_NAMES)
    result = dict(mapping)
    for source, target in overrides.items():
        if source not in known:
            hint = suggest_joint_names(source, names)
            raise UsageError(f"--map names joint {source!r}, which the rig does not have"
                             + (f" (did you mean {', '.join(map(repr, hint))}?)" if hint else ""))
        if target is not None and target not in valid:
            hint = suggest_joint_names(target)
            raise UsageError(f"--map maps {source!r} onto {target!r}, which is not a canonical joint"
                             + (f" (did you mean {', '.join(map(repr, hint))}?)" if hint else ""))
    for source, target in overrides.items():
        if target is None:
            result.pop(source, None)
            evidence[source] = ["override: unmapped"]
            continue
        for other, lab in list(result.items()):
            if lab == target and other != source and other not in overrides:
                del result[other]
                issues.append(MappingIssue("info", "override", f"{other!r} is no longer {target}: --map gives "
                                                               f"{target} to {source!r}"))
        result[source] = target
        evidence[source] = ["override: --map"]
    taken = [lab for lab in result.values()]
    dup = next((lab for lab in taken if taken.count(lab) > 1), None)
    if dup is not None:
        raise UsageError(f"--map gives canonical joint {dup!r} to several joints: "
                         f"{', '.join(s for s, t in result.items() if t == dup)}")
    order = {n: i for i, n in enumerate(names)}
    return dict(sorted(result.items(), key=lambda kv: order[kv[0]])), evidence


# ----------------------------------------------------------------------------------------------
# Mapping documents (--write-map OUT.json; toolkit.io.joint_map reads them back)


def mapping_document(result: JointMapping) -> dict:
    """What ``--write-map`` saves: the mapping, and the evidence beside it for reading."""
    return {"$schema": "joint-map.schema.json", "mapping": dict(result.mapping),
            "evidence": {k: list(v) for k, v in result.evidence.items()},
            "issues": [i.message for i in result.issues]}


def with_source_names(skeleton: Skeleton) -> Skeleton:
    """``skeleton`` with the joint names of its file (a reader may have renamed them to canonical)."""
    if not skeleton.source_names or list(skeleton.source_names) == list(skeleton.names):
        return skeleton
    # Several figures of one file may share joint names (two copies of a character; merge_figures gave
    # them a suffix): a name the file repeats stays the reader's unique one.
    from collections import Counter

    source = list(skeleton.source_names)
    repeated = Counter(source)
    names = [s if repeated[s] == 1 else n for s, n in zip(source, skeleton.names)]
    if len(set(names)) != len(names):
        names = list(skeleton.names)
    return Skeleton(names=names, parents=skeleton.parents, rest_local=skeleton.rest_local,
                    bind_world=skeleton.bind_world, metadata=dict(skeleton.metadata))


def check_mapping(result: JointMapping, *, strict: bool, where: str | None = None) -> None:
    """Under ``strict``, raise on any warning of the mapping (contradicting names, unmapped chains)."""
    if strict and result.warnings:
        from ..errors import ValidationError

        raise ValidationError("joint mapping: " + "; ".join(result.warnings), path=where)


def restrict(result: JointMapping, targets: Iterable[str]) -> dict[str, str]:
    """The mapping limited to the canonical joints a target skeleton has."""
    have = set(targets)
    return {s: t for s, t in result.mapping.items() if t in have}


def canonicalize_names(skeleton: Skeleton) -> tuple[Skeleton, str | None]:
    """Rename a human rig's joints to canonical names (keeping the old ones as ``source_names``).

    The mapping comes from the skeleton itself (topology and rest geometry,
    with the names as evidence: :func:`toolkit.ops.mapping.map_skeleton`).
    Returns the skeleton unchanged, and ``None``, when the rig is not
    recognized as a named human (fewer than :data:`MIN_CANONICAL_MATCHES`
    mapped joints whose names agree, unless the structure is complete and
    10 names agree) or nothing would change; otherwise the renamed skeleton
    and a one-line report (with any contradicting names).
    """
    match = map_skeleton(skeleton)
    # Renaming needs the names' word too: a complete human structure with at least half of the 19
    # joints of a minimal rig named so (MocapBank), or MIN_CANONICAL_MATCHES names that agree.
    complete = match.structural and not match.unmapped_chains and match.names_agreeing >= 10
    if match.names_agreeing < MIN_CANONICAL_MATCHES and not complete:
        return skeleton, None
    names = [match.mapping.get(n, n) for n in skeleton.names]
    if names == list(skeleton.names) or len(set(names)) != len(names):
        return skeleton, None
    source = list(skeleton.source_names) if skeleton.source_names else list(skeleton.names)
    renamed = Skeleton(names=tuple(names), parents=skeleton.parents, rest_local=skeleton.rest_local,
                       bind_world=skeleton.bind_world, source_names=tuple(source), metadata=dict(skeleton.metadata))
    changed = sum(a != b for a, b in zip(names, skeleton.names))
    extra = len(skeleton.names) - len(match.mapping)
    line = (f"joint names mapped onto the canonical skeleton ({match.scheme}): {len(match.mapping)} "
            f"matched, {changed} renamed, {extra} kept as extra joints"
            f"{' (by topology and rest geometry, names as evidence)' if match.structural else ''}")
    if match.warnings:
        line += "; " + "; ".join(match.warnings)
    return renamed, line
