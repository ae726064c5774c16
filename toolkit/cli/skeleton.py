"""``toolkit skeleton``: print the canonical skeleton."""
from __future__ import annotations

import argparse
import json

from ..canonical import aliases_of, canonical_joints, canonical_skeleton


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("skeleton", help="print the canonical 56-bone skeleton",
                       description="Print the canonical skeleton as a tree, or as JSON.")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(run=run)


def skeleton_document() -> dict:
    """The canonical skeleton as the JSON document ``toolkit skeleton --json`` prints."""
    skeleton = canonical_skeleton()
    joints = []
    for i, joint in enumerate(canonical_joints()):
        joints.append({
            "name": joint.name,
            "parent": joint.parent,
            "movable": joint.movable,
            "translation_channels": joint.translation_channels,
            "rest_translation": [round(float(x), 6) for x in skeleton.rest_local[i, :3, 3]],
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
    skeleton = canonical_skeleton()
    depths = skeleton.depths()
    for i, joint in enumerate(doc["joints"]):
        flags = "" if joint["movable"] else "  (fixed)"
        if joint["translation_channels"]:
            flags += "  (translates)"
        x, y, z = joint["rest_position"]
        print(f"{'  ' * int(depths[i])}{joint['name']}  [{x:+.3f} {y:+.3f} {z:+.3f}]{flags}")
    print(f"{doc['joint_count']} joints, {doc['movable_count']} movable")
    return 0
