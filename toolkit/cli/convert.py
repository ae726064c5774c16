"""``toolkit convert``: read any supported asset, write another format."""
from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any, Sequence

from .. import io
from ..errors import UsageError
from ..model import Asset
from ..ops.scene import pick_figure
from .summary import asset_summary

__all__ = ["add_parser", "add_import_options", "import_options", "apply_motion", "apply_saved_pose", "clip_first",
           "read_figure", "run"]


#: Re-exported from :mod:`toolkit.pipeline`, which is imported on first use: its motion, mapping and
#: Poser modules are not needed by ``bake-points``, ``info`` or ``inspect`` on a file without ``--motion``.
_PIPELINE_NAMES = frozenset({"apply_motion", "apply_saved_pose", "clip_first", "convert"})


def __getattr__(name: str) -> Any:
    if name in _PIPELINE_NAMES:
        from .. import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("convert", help="convert an asset between formats (by file extension)",
                       description="Convert a rigged asset; formats are chosen by extension.")
    p.add_argument("input", type=Path, help="input file (.cr2, .crz, .obj, .gltf, .glb, .usd, .usda, .usdc, .usdz, .fbx)")
    p.add_argument("-o", "--output", type=Path, required=True, help="output file; its extension picks the format")
    p.add_argument("--motion", type=Path, metavar="FILE",
                   help="a motion to put on the figure: joint-angle tracks (.csv, .json; rotations from the canonical "
                        "T-pose, retargeted by bone directions onto other rest poses), a Poser pose (.pz2, on the "
                        "figure's own rest), or a clip from any rig the toolkit reads (.bvh, .glb, .gltf, .usd*, .fbx), "
                        "retargeted by bone directions")
    p.add_argument("--clip", metavar="NAME",
                   help="which clip (name or 0-based index; default the first): with --motion, of the motion "
                        "file; else the input's clip to bind first (UsdSkel's animationSource; all clips are kept)")
    p.add_argument("--map", type=Path, metavar="FILE", dest="joint_map",
                   help="with --motion: JSON {source_joint: canonical_joint} over the automatic joint mapping")
    p.add_argument("--fps", type=float,
                   help="output frame rate; with --motion 24 to 30 (default: the tracks' own, else 25)")
    p.add_argument("--compensation", choices=("none", "paper", "foot-lock"),
                   help="pelvis translation compensation for --motion (default foot-lock; none on a figure "
                        "without the canonical hip and feet)")
    p.add_argument("--max-influences", type=int, choices=(4, 8),
                   help="influences per vertex written to glTF (default 4); a USD output keeps them all "
                        "unless this is given")
    p.add_argument("--embed", action="store_true", help=".gltf: embed the buffer as a data URI")
    p.add_argument("--strict", action="store_true",
                   help="fail on weights that do not sum to 1 instead of normalizing them, and on a motion whose "
                        "joint mapping has warnings (contradicting names, an unmapped limb chain)")
    p.add_argument("--json", action="store_true", help="print a machine-readable summary")
    add_import_options(p)
    p.set_defaults(run=run)


def add_import_options(p: argparse.ArgumentParser) -> None:
    """Options of the importers, shared by ``convert``, ``info``, ``inspect`` and ``bake-points``."""
    p.add_argument("--figure", metavar="NAME",
                   help="a stage with several skeletons (.usd*): the one to read (prim path, name or 0-based "
                        "index; default the first bound one); the report lists the others")
    poser = p.add_argument_group("Poser figures (.cr2, .crz)")
    poser.add_argument("--geometry", type=Path, help="the figure's OBJ, when figureResFile cannot be found")
    poser.add_argument("--scale", type=float, help="meters per Poser unit (default 2.62128: 1 PNU = 8.6 ft)")
    poser.add_argument("--canonical-only", action="store_true", help="drop joints beyond the canonical 56")
    poser.add_argument("--require-canonical", action="store_true",
                       help="fail when the figure does not map onto the canonical skeleton")
    poser.add_argument("--morphs", default="all", metavar="all|none|NAME,...",
                       help="morph targets (targetGeom) to keep as blend shapes, weighted by their dials: all "
                            "(default), none, or names such as head.Frown (or just Frown)")
    poser.add_argument("--pose", choices=("rest", "saved"), default="rest",
                       help="saved: pose the figure as its CR2 was saved (the actors' keys at frame 0), as a "
                            "one-frame clip; rest (default): the geometry's rest pose")
    poser.add_argument("--rest", choices=("figure", "t-pose"), default="figure",
                       help="rest pose of the output: the figure's own (default), or re-posed onto the canonical "
                            "T-pose (a --motion moves the limbs the same way in both)")
    from .safety_options import add_safety_options

    add_safety_options(p)


def import_options(args: argparse.Namespace) -> dict:
    """Reader keyword arguments from the parsed command line."""
    options = {"geometry": args.geometry, "canonical_only": args.canonical_only,
               "require_canonical": args.require_canonical, "rest": args.rest,
               "figure": getattr(args, "figure", None),
               "morphs": getattr(args, "morphs", "all")}
    if args.scale is not None:
        options["scale"] = args.scale
    if getattr(args, "max_influences", None):
        options["max_influences"] = args.max_influences
    return options


def read_figure(args: argparse.Namespace, outputs: Sequence[Path] = (), libraries: Sequence[str] = ()) -> Asset:
    """The input, narrowed to ``--figure`` when given: a USD skeleton at reading time (path, name or
    index), any other format's root hierarchy afterwards (root joint name or index). The libraries the
    writers of ``outputs`` need, and ``libraries``, load while it is read
    (:func:`toolkit.io.read_while_loading`)."""
    options = import_options(args)
    figure = options.pop("figure", None)
    is_usd = args.input.suffix.lower() in (".usd", ".usda", ".usdc", ".usdz")
    asset = io.read_while_loading(args.input, outputs, libraries=libraries,
                                  fps=None if getattr(args, "motion", None) else getattr(args, "fps", None),
                                  strict=getattr(args, "strict", False), **options,
                                  **({"figure": figure} if is_usd else {}))
    if figure is not None and not is_usd:
        try:
            asset = pick_figure(asset, figure)
        except UsageError as exc:
            raise UsageError(exc.message, path=args.input) from None
    return asset


def run(args: argparse.Namespace) -> int:
    from ..pipeline import convert

    options = import_options(args)
    options.pop("max_influences", None)
    result = convert(args.input, args.output, motion=args.motion, fps=args.fps, compensation=args.compensation,
                     clip=args.clip, joint_map=args.joint_map, pose=getattr(args, "pose", "rest"),
                     strict=args.strict, max_influences=args.max_influences, embed=args.embed, **options)
    seconds = result.seconds
    drift = result.drift
    summary = asset_summary(result.asset)
    summary.update({"input": str(args.input), "output": str(args.output), "seconds": round(seconds, 4),
                    "bytes": result.bytes})
    if drift is not None:
        summary["drift"] = drift
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        clips = ", ".join(f"{c['name']} ({c['frames']} frames at {c['fps']:g} fps)" for c in summary["animations"])
        meshes = ", ".join(f"{m['name']} ({m['vertices']} vertices)" for m in summary["meshes"])
        print(f"wrote {args.output} ({summary['bytes']} bytes) in {seconds:.2f} s: "
              f"{summary['joints']} joints; meshes: {meshes or 'none'}; clips: {clips or 'none'}")
        pose = (drift or {}).get("pose")
        if pose is not None and "note" in pose:
            print(f"pose: {pose['note']}")
        elif pose is not None:
            print(f"pose: {len(pose['applied'])} actors applied; not applied: "
                  f"{', '.join(pose['not_applied']) or 'none'}")
            if pose.get("morphs") or pose.get("morphs_not_applied"):
                lacking = pose.get("morphs_not_applied", [])
                print(f"pose: {len(pose.get('morphs', []))} morph dials applied" +
                      (f"; the figure lacks {', '.join(lacking[:8])}{' ...' if len(lacking) > 8 else ''}"
                       if lacking else ""))
        up = (drift or {}).get("mapping", {}).get("up_axis", "+Y")
        if up != "+Y":
            print(f"  note: the motion's rig stands {up} up: turned +Y up to drive the figure")
        for line in (drift or {}).get("mapping", {}).get("warnings", []):
            print(f"  warning: {line}")
    return 0
