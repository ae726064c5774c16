"""One conversion pipeline: read, put a motion on, compensate, validate, write.

``toolkit convert`` and :mod:`toolkit.batch` both call :func:`convert`; the
library never depends on its command line.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from . import io
from .conventions import DEFAULT_FPS, MAX_VIDEO_FPS, MIN_VIDEO_FPS
from .errors import UsageError, ValidationError
from .io.poser import pose_onto
from .io.tracks import POSE_EXTENSIONS, read_tracks
from .model import Asset
from .ops.bake import bake_motion
from .ops.compensate import compensate
from .ops.resample import resample
from .ops.retarget import retarget
from .ops.validate import validate_asset


@dataclass
class ConversionReport:
    """What :func:`convert` did: the asset it wrote, where, how big, how long, and the motion's drift."""

    input: Path
    output: Path
    asset: Asset
    seconds: float
    bytes: int
    drift: dict | None = None
    extra: dict = field(default_factory=dict)


def apply_motion(asset: Asset, motion: Path, *, fps: float | None, compensation: str) -> tuple[Asset, dict]:
    """Put a motion (track file or BVH) on ``asset``'s skeleton, compensate the pelvis; returns a report."""
    if asset.skeleton is None:
        raise UsageError("the input has no skeleton to put a motion on", path=motion)
    report: dict = {}
    if motion.suffix.lower() == ".bvh":
        source = io.read(motion)
        rate = fps or DEFAULT_FPS
        _check_rate(rate)
        clip, retargeted = retarget(source.skeleton, source.animations[0], asset.skeleton)
        clip = resample(clip, rate)
        clip = replace(clip, name=motion.stem)
        report["retarget"] = retargeted.as_dict()
    else:
        tracks = read_tracks(motion)
        if motion.suffix.lower() in POSE_EXTENSIONS:
            tracks, report["pose"] = pose_onto(asset.skeleton, tracks)
        rate = fps or tracks.fps
        _check_rate(rate)
        # Track files are rotations from the canonical T-pose (retargeted onto other rest poses by bone
        # directions); a Poser pose turns the figure's own rest.
        relative_to = "figure" if motion.suffix.lower() in POSE_EXTENSIONS else "canonical"
        clip, retargeted = bake_motion(asset.skeleton, tracks, fps=rate, name=motion.stem, relative_to=relative_to)
        if retargeted is not None:
            report["retarget"] = retargeted
    clip, before, after = compensate(asset.skeleton, clip, compensation)
    report.update({"compensation": compensation, "before": before.as_dict(), "after": after.as_dict()})
    return replace(asset, animations=(clip,)), report


def _check_rate(rate: float) -> None:
    if not MIN_VIDEO_FPS <= rate <= MAX_VIDEO_FPS:
        raise UsageError(f"--fps {rate:g} is outside {MIN_VIDEO_FPS:g}..{MAX_VIDEO_FPS:g}, the paper's playback range")


def convert(input: str | os.PathLike[str], output: str | os.PathLike[str], *,
            motion: str | os.PathLike[str] | None = None, fps: float | None = None,
            compensation: str | None = None, strict: bool = False, max_influences: int = 4,
            embed: bool = False, **read_options: Any) -> ConversionReport:
    """Convert one asset: read ``input``, bake ``motion`` onto it, validate, write ``output``."""
    input, output = Path(input), Path(output)
    if input.resolve() == output.resolve():
        raise UsageError("input and output are the same file", path=output)
    start = time.perf_counter()
    asset = io.read(input, fps=None if motion else fps, strict=strict, max_influences=max_influences,
                    **read_options)
    drift = None
    if motion is not None:
        asset, drift = apply_motion(asset, Path(motion), fps=fps, compensation=compensation or "foot-lock")
    elif compensation is not None:
        raise UsageError("--compensation needs --motion")
    if strict:
        report = validate_asset(asset)
        if not report.ok:
            raise ValidationError("; ".join(str(f) for f in report.errors), path=input)
    io.write(asset, output, max_influences=max_influences, embed=embed)
    seconds = time.perf_counter() - start
    return ConversionReport(input=input, output=output, asset=asset, seconds=seconds,
                            bytes=output.stat().st_size, drift=drift)
