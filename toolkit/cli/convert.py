"""``toolkit convert``: read any supported asset, write another format."""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from dataclasses import replace

from .. import io
from ..conventions import DEFAULT_FPS, MAX_VIDEO_FPS, MIN_VIDEO_FPS
from ..errors import ReadError, UsageError, ValidationError
from ..io.joint_map import read_mapping_file
from ..io.poser import pose_onto
from ..io.tracks import POSE_EXTENSIONS, TRACK_EXTENSIONS, read_tracks
from ..model import Asset
from ..ops.bake import bake_motion
from ..ops.compensate import compensate, tracks_have_root_height
from ..ops.retarget import retarget_motion
from ..ops.scene import figure_roots, pick_figure
from ..ops.validate import validate_asset
from .summary import asset_summary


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
                   help="pelvis translation compensation for --motion (default foot-lock)")
    p.add_argument("--max-influences", type=int, choices=(4, 8), default=4,
                   help="influences per vertex written to glTF (default 4)")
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


def apply_motion(asset: Asset, motion: Path, *, fps: float | None, compensation: str, clip: str | None = None,
                 joint_map: Path | None = None, strict: bool = False) -> tuple[Asset, dict]:
    """Put a motion (track file, pose, or a clip of any rig) on ``asset``'s skeleton, compensate the pelvis.

    Returns the asset with that one clip, and a report (the joint mapping and
    its warnings, the retarget, the drift before and after).
    """
    if asset.skeleton is None:
        raise UsageError("the input has no skeleton to put a motion on", path=motion)
    roots = figure_roots(asset)
    if len(roots) > 1:
        raise UsageError(f"the input holds {len(roots)} figures; pick the one to put the motion on with --figure "
                         f"({', '.join(f'{i}: {n}' for i, n in enumerate(roots))})", path=motion)
    report: dict = {}
    if motion.suffix.lower() in TRACK_EXTENSIONS + POSE_EXTENSIONS:
        if clip is not None or joint_map is not None:
            raise UsageError("--clip and --map apply to a motion on a rig (.bvh, .glb, .gltf, .usd*), "
                             "not to track files", path=motion)
        tracks = read_tracks(motion)
        if motion.suffix.lower() in POSE_EXTENSIONS:
            tracks, report["pose"] = pose_onto(asset.skeleton, tracks)
        rate = fps or tracks.fps
        _check_rate(rate)
        # Track files are rotations from the canonical T-pose (retargeted onto other rest poses by bone
        # directions); a Poser pose turns the figure's own rest.
        relative_to = "figure" if motion.suffix.lower() in POSE_EXTENSIONS else "canonical"
        baked, retargeted = bake_motion(asset.skeleton, tracks, fps=rate, name=motion.stem, relative_to=relative_to)
        if retargeted is not None:
            report["retarget"] = retargeted
        own_height = tracks_have_root_height(tracks)
    else:
        rate = fps or DEFAULT_FPS
        _check_rate(rate)
        overrides = None if joint_map is None else read_mapping_file(joint_map)
        baked, retargeted, own_height = retarget_motion(io.read(motion), asset.skeleton, fps=rate, clip=clip,
                                                        overrides=overrides, strict=strict, path=motion)
        baked = baked if clip is not None else replace(baked, name=motion.stem)
        report.update(retargeted)
    baked, before, after = compensate(asset.skeleton, baked, compensation, root_height=own_height)
    report.update({"compensation": compensation, "root_height": "motion's own" if own_height else "foot-lock",
                   "before": before.as_dict(), "after": after.as_dict()})
    return replace(asset, animations=(baked,)), report


def apply_saved_pose(asset: Asset, figure: Path) -> tuple[Asset, dict]:
    """Pose a Poser figure as its file was saved: its actors' keys at frame 0 as a one-frame clip."""
    from ..io.poser import read_pose

    if figure.suffix.lower() not in (".cr2", ".crz"):
        raise UsageError("--pose saved needs a Poser figure (.cr2, .crz) as input", path=figure)
    try:
        tracks = read_pose(figure)
    except ReadError as exc:
        if "no rotate/translate channels" not in exc.message:
            raise
        return asset, {"pose": {"applied": [], "note": "the figure was saved in its rest pose"}}
    tracks, report = pose_onto(asset.skeleton, tracks)
    clip, _ = bake_motion(asset.skeleton, tracks, name="saved pose", relative_to="figure")
    return replace(asset, animations=(clip,)), {"pose": report}


def clip_first(asset: Asset, clip: str, *, path: Path | None = None) -> Asset:
    """``asset`` with the chosen clip first (the one UsdSkel binds), the others after it in their order."""
    if not asset.animations:
        raise UsageError("--clip needs --motion (the input has no clips of its own to pick from)", path=path)
    k = asset.clip_index(clip, path=path)
    clips = list(asset.animations)
    return replace(asset, animations=(clips[k], *clips[:k], *clips[k + 1:]))


def _check_rate(rate: float) -> None:
    if not MIN_VIDEO_FPS <= rate <= MAX_VIDEO_FPS:
        raise UsageError(f"--fps {rate:g} is outside {MIN_VIDEO_FPS:g}..{MAX_VIDEO_FPS:g}, the paper's playback range")


def read_figure(args: argparse.Namespace) -> Asset:
    """The input, narrowed to ``--figure`` when given: a USD skeleton at reading time (path, name or
    index), any other format's root hierarchy afterwards (root joint name or index)."""
    options = import_options(args)
    figure = options.pop("figure", None)
    is_usd = args.input.suffix.lower() in (".usd", ".usda", ".usdc", ".usdz")
    asset = io.read(args.input, fps=None if getattr(args, "motion", None) else getattr(args, "fps", None),
                    strict=getattr(args, "strict", False), **options, **({"figure": figure} if is_usd else {}))
    if figure is not None and not is_usd:
        try:
            asset = pick_figure(asset, figure)
        except UsageError as exc:
            raise UsageError(exc.message, path=args.input) from None
    return asset


def run(args: argparse.Namespace) -> int:
    if args.input.resolve() == args.output.resolve():
        raise UsageError("input and output are the same file", path=args.output)
    start = time.perf_counter()
    asset = read_figure(args)
    drift = None
    if getattr(args, "pose", "rest") == "saved":
        if args.motion is not None:
            raise UsageError("--pose saved and --motion both pose the figure; give one of them")
        asset, drift = apply_saved_pose(asset, args.input)
    if args.motion is not None:
        asset, drift = apply_motion(asset, args.motion, fps=args.fps, compensation=args.compensation or "foot-lock",
                                    clip=args.clip, joint_map=args.joint_map, strict=args.strict)
    else:
        if args.clip is not None:
            asset = clip_first(asset, args.clip, path=args.input)
        for given, option in ((args.compensation, "--compensation"),
                              (args.joint_map, "--map")):
            if given is not None:
                raise UsageError(f"{option} needs --motion")
    if args.strict:
        report = validate_asset(asset)
        if not report.ok:
            raise ValidationError("; ".join(str(f) for f in report.errors), path=args.input)
    io.write(asset, args.output, max_influences=args.max_influences, embed=args.embed)
    seconds = time.perf_counter() - start
    summary = asset_summary(asset)
    summary.update({"input": str(args.input), "output": str(args.output), "seconds": round(seconds, 4),
                    "bytes": args.output.stat().st_size})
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
        if pose is not None:
            print(f"pose: {len(pose['applied'])} actors applied; not applied: "
                  f"{', '.join(pose['not_applied']) or 'none'}")
        for line in (drift or {}).get("mapping", {}).get("warnings", []):
            print(f"  warning: {line}")
    return 0
