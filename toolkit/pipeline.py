"""One conversion pipeline: read, put a motion on, compensate, validate, write.

``toolkit convert`` and :mod:`toolkit.batch` both call :func:`convert`; the
library never depends on its command line.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

from . import io
from .conventions import DEFAULT_FPS, MAX_VIDEO_FPS, MIN_VIDEO_FPS
from .errors import ReadError, UsageError, ValidationError
from .io.joint_map import read_mapping_file
from .io.poser import pose_onto
from .io.tracks import POSE_EXTENSIONS, TRACK_EXTENSIONS, read_tracks
from .model.tracks import SHAPE_PREFIX, EulerTracks
from .model import Asset
from .ops.bake import bake_motion
from .ops.compensate import compensate, missing_drift_joints, tracks_have_root_height
from .ops.retarget import retarget_motion
from .ops.scene import figure_roots, pick_figure

if TYPE_CHECKING:  # pragma: no cover
    from .validation import FileResult


@dataclass
class ConversionReport:
    """What :func:`convert` did: the asset it wrote, where, how big, how long, and the motion's drift."""

    input: Path
    outputs: list[Path]
    asset: Asset
    seconds: float
    sizes: list[int]
    #: The motion's report (pelvis drift before and after compensation, retargeting), or ``None``.
    drift: dict | None = None
    #: With ``validate=True``: one :class:`toolkit.validation.FileResult` per output.
    validation: list[FileResult] = field(default_factory=list)

    @property
    def output(self) -> Path:
        """The first (usually the only) output."""
        return self.outputs[0]

    @property
    def bytes(self) -> int:
        """Size of the first output, bytes."""
        return self.sizes[0]

    @property
    def validation_errors(self) -> int:
        """Errors found by validating the outputs (an unreadable output counts as one)."""
        return sum(r.errors + (r.error is not None) for r in self.validation)


def apply_motion(asset: Asset, motion: Path, *, fps: float | None, compensation: str | None,
                 clip: str | None = None, joint_map: Path | None = None,
                 strict: bool = False) -> tuple[Asset, dict]:
    """Put a motion (track file, pose, or a clip of any rig) on ``asset``'s skeleton, compensate the pelvis.

    ``compensation``: ``"none"``, ``"paper"`` or ``"foot-lock"`` (see :func:`toolkit.ops.compensate.compensate`);
    None is foot-lock on a figure with the canonical ``hip``, ``lFoot`` and ``rFoot``, and none on one
    without them (an upper body, a hand), which is reported. Drift is measured only where those joints are.

    Returns the asset with that one clip, and a report (the joint mapping and
    its warnings, the retarget, the drift before and after).

    Example
    -------
    >>> from pathlib import Path
    >>> import toolkit
    >>> figure = toolkit.read("fixtures/poser/Runtime/Libraries/Character/toolkit/humanoid.cr2")
    >>> waving, report = apply_motion(figure, Path("fixtures/motions/wave.csv"), fps=25,
    ...                               compensation="foot-lock")
    >>> waving.animations[0].name, waving.animations[0].fps, report["compensation"]
    ('wave', 25.0, 'foot-lock')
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
            tracks = _pose_morphs(asset, tracks, report["pose"], motion)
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
    missing = missing_drift_joints(asset.skeleton)
    if missing:
        if compensation not in (None, "none"):
            raise UsageError(f"--compensation {compensation} needs the canonical joints {', '.join(missing)}, which "
                             f"the figure does not have; use --compensation none", path=motion)
        report.update({"compensation": "none", "drift": f"not measured: the figure has no {', '.join(missing)}"})
        return replace(asset, animations=(baked,)), report
    compensation = compensation or "foot-lock"
    baked, before, after = compensate(asset.skeleton, baked, compensation, root_height=own_height)
    report.update({"compensation": compensation, "root_height": "motion's own" if own_height else "foot-lock",
                   "before": before.as_dict(), "after": after.as_dict()})
    return replace(asset, animations=(baked,)), report


def apply_saved_pose(asset: Asset, figure: Path) -> tuple[Asset, dict]:
    """Pose a Poser figure as its file was saved: its actors' keys at frame 0 as a one-frame clip."""
    from .io.poser import read_pose

    assert asset.skeleton is not None, "a Poser figure has a skeleton"
    if figure.suffix.lower() not in (".cr2", ".crz"):
        raise UsageError("--pose saved needs a Poser figure (.cr2, .crz) as input", path=figure)
    try:
        tracks = read_pose(figure)
    except ReadError as exc:
        if "no rotate/translate channels" not in exc.message:
            raise
        return asset, {"pose": {"applied": [], "note": "the figure was saved in its rest pose"}}
    # The CR2's morph dials are its blend shapes' default weights already: only the joints are posed.
    dials = [c for c in tracks.columns if c.startswith(SHAPE_PREFIX)]
    if len(dials) == len(tracks.columns):
        return asset, {"pose": {"applied": [], "note": "the figure was saved in its rest pose"}}
    tracks = _without_columns(tracks, dials)
    try:
        tracks, report = pose_onto(asset.skeleton, tracks)
    except ValidationError:
        # Only channels of items that are no joint of this skeleton (a generic rig's BODY); at their rest values
        # (every key 0) the figure was saved in its rest pose.
        if tracks.values.any():
            raise
        return asset, {"pose": {"applied": [], "note": "the figure was saved in its rest pose"}}
    clip, _ = bake_motion(asset.skeleton, tracks, name="saved pose", relative_to="figure")
    return replace(asset, animations=(clip,)), {"pose": report}


def _without_columns(tracks: EulerTracks, drop: list[str]) -> EulerTracks:
    """``tracks`` without the columns ``drop``; a ValidationError when none would be left."""
    if not drop:
        return tracks
    keep = [k for k, c in enumerate(tracks.columns) if c not in drop]
    if not keep:
        raise ValidationError("the pose drives none of the figure's joints or blend shapes",
                              path=tracks.metadata.get("source"))
    return replace(tracks, columns=tuple(tracks.columns[k] for k in keep), values=tracks.values[:, keep])


def _pose_morphs(asset: Asset, tracks: EulerTracks, report: dict, motion: Path) -> EulerTracks:
    """A pose's morph dials (``shape:actor.morph``) kept for the blend shapes the figure has; the rest reported."""
    have = {shape.name for mesh in asset.meshes for shape in mesh.blend_shapes}
    dials = [c for c in tracks.columns if c.startswith(SHAPE_PREFIX)]
    lacking = [c for c in dials if c[len(SHAPE_PREFIX):] not in have]
    report["morphs"] = [c[len(SHAPE_PREFIX):] for c in dials if c not in lacking]
    report["morphs_not_applied"] = [c[len(SHAPE_PREFIX):] for c in lacking]
    return _without_columns(tracks, lacking)


def clip_first(asset: Asset, clip: str, *, path: Path | None = None) -> Asset:
    """``asset`` with the chosen clip first (the one UsdSkel binds), the others after it in their order.

    Example
    -------
    >>> from dataclasses import replace
    >>> from toolkit.creation import humanoid, wave_motion
    >>> figure = replace(humanoid(), animations=(wave_motion(seconds=0.5), replace(wave_motion(seconds=1.0),
    ...                                                                             name="long")))
    >>> [c.name for c in clip_first(figure, "long").animations]
    ['long', 'wave']
    """
    if not asset.animations:
        raise UsageError("--clip needs --motion (the input has no clips of its own to pick from)", path=path)
    k = asset.clip_index(clip, path=path)
    clips = list(asset.animations)
    return replace(asset, animations=(clips[k], *clips[:k], *clips[k + 1:]))


def _check_rate(rate: float) -> None:
    if not MIN_VIDEO_FPS <= rate <= MAX_VIDEO_FPS:
        raise UsageError(f"--fps {rate:g} is outside {MIN_VIDEO_FPS:g}..{MAX_VIDEO_FPS:g}, the paper's playback range")


def output_influences(output: Path, max_influences: int | None) -> int | None:
    """The influence limit for writing ``output``: the one asked for, else glTF's 4 and no limit for
    USD (UsdSkel takes any count per point; truncating a 6-influence Blender rig to 4 moved it 0.012 m)."""
    if max_influences is not None:
        return max_influences
    return None if output.suffix.lower() in (".usd", ".usda", ".usdc", ".usdz") else 4


def convert(input: str | os.PathLike[str], output: str | os.PathLike[str] | Sequence[str | os.PathLike[str]], *,
            motion: str | os.PathLike[str] | None = None, fps: float | None = None,
            compensation: str | None = None, clip: str | None = None,
            joint_map: str | os.PathLike[str] | None = None, pose: str = "rest", strict: bool = False,
            max_influences: int | None = None, embed: bool = False, validate: bool = False,
            **read_options: Any) -> ConversionReport:
    """Convert one asset: read, pick a clip, put a motion on, compensate, validate, write.

    Parameters
    ----------
    input : path
        Any readable asset (``.cr2 .crz .obj .bvh .gltf .glb .usd .usda .usdc .usdz``).
    output : path or sequence of paths
        Where to write; each extension picks the format. Written atomically.
    motion : path, optional
        Joint-angle tracks (``.csv``, ``.json``), a Poser pose (``.pz2``) or a ``.bvh``
        (retargeted) baked onto the figure as its only clip (see :func:`apply_motion`).
    fps : float, optional
        Output frame rate (24-30 with a motion; default the tracks' own, else 25).
    compensation : {"foot-lock", "paper", "none"}, optional
        Pelvis compensation of the motion (default foot-lock, or none on a figure without the
        canonical hip and feet); only with ``motion``.
    clip : str, optional
        Which clip (name or 0-based index): with ``motion``, of the motion file; else the
        input's clip to bind first (:func:`clip_first`; all clips are kept).
    joint_map : path, optional
        With ``motion``: a JSON ``{source_joint: canonical_joint}`` over the automatic mapping.
    pose : {"rest", "saved"}
        ``"saved"``: a Poser figure posed as its file was saved (:func:`apply_saved_pose`).
    strict : bool
        Fail on weights that do not sum to 1, and on any validation error before writing.
    max_influences : {4, 8}, optional
        Influences per vertex: glTF writes 4 (the default) or 8; a USD output keeps every
        influence of the asset unless this is given.
    embed : bool
        ``.gltf``: embed the buffer as a data URI.
    validate : bool
        Read every output back and validate it (:func:`toolkit.validation.validate_file`);
        the findings are in the report, nothing is raised for them.
    **read_options
        Reader options, e.g. ``geometry=``, ``scale=``, ``rest=`` for Poser figures; ``figure=``
        (path, name or index) picks one figure of a file that holds several.

    Returns
    -------
    ConversionReport

    Example
    -------
    >>> import tempfile, pathlib, toolkit
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> report = toolkit.convert("fixtures/humanoid-wave.glb", [out / "wave.usdc", out / "wave.glb"],
    ...                          validate=True)
    >>> [p.name for p in report.outputs], report.validation_errors
    (['wave.usdc', 'wave.glb'], 0)
    """
    input = Path(input)
    outputs = [Path(output)] if isinstance(output, (str, os.PathLike)) else [Path(o) for o in output]
    if not outputs:
        raise UsageError("no output to write")
    for out in outputs:
        if input.resolve() == out.resolve():
            raise UsageError("input and output are the same file", path=out)
    start = time.perf_counter()
    figure = read_options.pop("figure", None)
    is_usd = input.suffix.lower() in (".usd", ".usda", ".usdc", ".usdz")
    asset = io.read_while_loading(input, outputs, fps=None if motion else fps, strict=strict,
                                  max_influences=max_influences or 4, **read_options,
                                  **({"figure": figure} if is_usd else {}))
    if figure is not None and not is_usd:
        try:
            asset = pick_figure(asset, figure)
        except UsageError as exc:
            raise UsageError(exc.message, path=input) from None
    drift = None
    if pose == "saved":
        if motion is not None:
            raise UsageError("--pose saved and --motion both pose the figure; give one of them")
        asset, drift = apply_saved_pose(asset, input)
    if motion is not None:
        asset, drift = apply_motion(asset, Path(motion), fps=fps, compensation=compensation,
                                    clip=clip, joint_map=None if joint_map is None else Path(joint_map),
                                    strict=strict)
    else:
        if clip is not None:
            asset = clip_first(asset, clip, path=input)
        for given, option in ((compensation, "--compensation"), (joint_map, "--map")):
            if given is not None:
                raise UsageError(f"{option} needs --motion")
    if strict:
        from .ops.validate import validate_asset  # only with --strict

        report = validate_asset(asset)
        if not report.ok:
            raise ValidationError("; ".join(str(f) for f in report.errors), path=input)
    checked: list[FileResult] = []
    for out in outputs:
        limit = output_influences(out, max_influences)
        io.write(asset, out, max_influences=limit, embed=embed)
        if validate:
            from .validation import validate_file

            checked.append(validate_file(out, max_influences=limit))
    seconds = time.perf_counter() - start
    return ConversionReport(input=input, outputs=outputs, asset=asset, seconds=seconds,
                            sizes=[o.stat().st_size for o in outputs], drift=drift, validation=checked)
