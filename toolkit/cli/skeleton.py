"""``toolkit skeleton``: print the canonical skeleton."""
from __future__ import annotations

import argparse
import json

from ..canonical import aliases_of, canonical_joints


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("skeleton", help="print the canonical 56-bone skeleton",
                       description="Print the canonical skeleton as a tree, or as JSON.")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(run=run)


def skeleton_document() -> dict:
    """The canonical skeleton as the JSON document ``toolkit skeleton --json`` prints.

    Built from the joint table without numpy (this command's start-up is mostly numpy's import):
    a rest translation is the head minus the parent's head, as in
    :func:`toolkit.canonical.canonical_skeleton`'s ``rest_local``.
    """
    joints = []
    heads = {joint.name: joint.head for joint in canonical_joints()}
    for joint in canonical_joints():
        parent_head = heads[joint.parent] if joint.parent is not None else (0.0, 0.0, 0.0)
        joints.append({
            "name": joint.name,
            "parent": joint.parent,
            "movable": joint.movable,
            "translation_channels": joint.translation_channels,
            "rest_translation": [round(h - q, 6) for h, q in zip(joint.head, parent_head)],
            "rest_position": list(joint.head),
            "aliases": aliases_of(joint.name),
        })
    return {"name": "toolkit-canonical-56", "units": "meters", "up_axis": "+Y",
            "forward_axis": "+Z", "joint_count": len(joints),
            "movable_count": sum(j["movable"] for j in joints), "joints": joints}


def run(args: argparse.Namespace) -> int:
    doc = skeleton_document()
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    depth: dict[str | None, int] = {None: -1}
    for joint in doc["joints"]:          # parents first
        depth[joint["name"]] = depth[joint["parent"]] + 1
    for joint in doc["joints"]:
        flags = "" if joint["movable"] else "  (fixed)"
        if joint["translation_channels"]:
            flags += "  (translates)"
        x, y, z = joint["rest_position"]
        print(f"{'  ' * depth[joint['name']]}{joint['name']}  [{x:+.3f} {y:+.3f} {z:+.3f}]{flags}")
    print(f"{doc['joint_count']} joints, {doc['movable_count']} movable")
    return 0
