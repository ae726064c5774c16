"""``toolkit info``: what was imported from a file."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..errors import UsageError, ValidationError
from ..io.joint_map import read_mapping_file, write_mapping_file
from ..ops.mapping import map_skeleton, mapping_document, with_source_names
from .convert import add_import_options, read_figure
from .summary import asset_summary


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="print what a file holds once imported",
                       description="Joints (mapped to the canonical skeleton, missing, extra), meshes, "
                                   "influence statistics, animation clips and import warnings.")
    p.add_argument("input", type=Path)
    p.add_argument("--json", action="store_true", help="machine-readable output")
    mapping = p.add_argument_group("joint mapping (how the rig maps onto the canonical skeleton)")
    mapping.add_argument("--mapping", action="store_true",
                         help="print each joint's canonical counterpart and the evidence for it (topology, "
                              "rest geometry, names), and the mapping's warnings")
    mapping.add_argument("--map", type=Path, metavar="FILE", dest="joint_map",
                         help="JSON {source_joint: canonical_joint} applied over the automatic mapping")
    mapping.add_argument("--write-map", type=Path, metavar="OUT.json",
                         help="save the mapping (with its evidence) as JSON, to edit and pass back with --map")
    mapping.add_argument("--strict", action="store_true",
                         help="exit 1 when the mapping has warnings (contradicting names, unmapped limb chains)")
    add_import_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    asset = read_figure(args)
    summary = {"input": str(args.input), **asset_summary(asset)}
    found = None
    if (args.mapping or args.joint_map or args.write_map or args.strict) and asset.skeleton is None:
        raise UsageError("the file has no skeleton to map", path=args.input)
    if asset.skeleton is not None:
        overrides = None if args.joint_map is None else read_mapping_file(args.joint_map)
        found = map_skeleton(with_source_names(asset.skeleton), overrides)
        summary["mapping"] = found.as_dict()
        if args.write_map is not None:
            write_mapping_file(mapping_document(found), args.write_map)
    if args.json:
        print(json.dumps(summary, indent=2))
        return _mapping_status(found, args)
    if found is not None and args.mapping:
        print_mapping(found, asset.skeleton)
    print(f"{args.input}")
    print(f"  joints: {summary['joints']}")
    if "canonical" in summary:
        c = summary["canonical"]
        print(f"  canonical mapping ({c['scheme']}): {c['mapped']} of 56 mapped, "
              f"{len(c['missing'])} missing, {len(c['extra'])} extra")
        if c["extra"]:
            print(f"    extra: {', '.join(c['extra'][:12])}{' ...' if len(c['extra']) > 12 else ''}")
    for m in summary["meshes"]:
        line = (f"  mesh {m['name']}: {m['vertices']} vertices, {m['faces']} triangles, {m['groups']} groups, "
                f"{m['materials']} materials")
        if m["skinned"]:
            inf = m["influences"]
            line += f"; influences max {inf['max']}, mean {inf['mean']}"
        print(line)
    for a in summary["animations"]:
        print(f"  clip {a['name']}: {a['frames']} frames at {a['fps']:g} fps, {a['duration']:.3f} s")
    for line in summary["report"]:
        print(f"  warning: {line}")
    if found is not None and not args.mapping:
        for line in found.warnings:
            print(f"  warning: joint mapping: {line}")
    return _mapping_status(found, args)


def _mapping_status(found, args: argparse.Namespace) -> int:
    if found is not None and args.strict and found.warnings:
        raise ValidationError("joint mapping: " + "; ".join(found.warnings), path=args.input)
    return 0


def print_mapping(found, skeleton) -> None:
    """The mapping, one joint a line with its evidence, then its findings."""
    names = list(skeleton.source_names or skeleton.names)
    how = "topology and rest geometry, names as evidence" if found.structural else "names only"
    print(f"joint mapping ({how}; names best match {found.scheme}): {len(found.mapping)} of "
          f"{len(names)} joints mapped")
    width = max((len(n) for n in names), default=0)
    for name in names:
        target = found.mapping.get(name, "-")
        why = "; ".join(found.evidence.get(name, [])) or "no canonical counterpart (extra joint)"
        print(f"  {name:<{width}}  {target:<9}  {why}")
    for issue in found.issues:
        print(f"  {issue.severity}: {issue.message}")
