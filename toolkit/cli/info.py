"""``toolkit info``: what was imported from a file."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from .. import io
from .convert import add_import_options, import_options
from .summary import asset_summary


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="print what a file holds once imported",
                       description="Joints (mapped to the canonical skeleton, missing, extra), meshes, "
                                   "influence statistics, animation clips and import warnings.")
    p.add_argument("input", type=Path)
    p.add_argument("--json", action="store_true", help="machine-readable output")
    add_import_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    asset = io.read(args.input, **import_options(args))
    summary = {"input": str(args.input), **asset_summary(asset)}
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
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
    return 0
