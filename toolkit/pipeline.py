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
from .errors import UsageError, ValidationError
from .io.poser import pose_onto
from .io.tracks import POSE_EXTENSIONS, read_tracks
from .model import Asset
from .ops.bake import bake_motion
from .ops.compensate import compensate
from .ops.resample import resample
from .ops.retarget import retarget
from .ops.validate import validate_asset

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


def apply_motion(asset: Asset, motion: Path, *, fps: float | None, compensation: str) -> tuple[Asset, dict]:
    """Put a motion (track file or BVH) on ``asset``'s skeleton, compensate the pelvis; returns a report.

    Track files (``.csv``, ``.json``, ``.pz2``) are baked at ``fps`` (default the
    tracks' own); a ``.bvh`` is retargeted by bone directions and resampled to
    ``fps`` (default 25). The asset comes back with the motion as its only clip.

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
    report: dict = {}
    if motion.suffix.lower() == ".bvh":
        source = io.read(motion)
        assert source.skeleton is not None, "the BVH reader always gives a skeleton"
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
        clip, baked = bake_motion(asset.skeleton, tracks, fps=rate, name=motion.stem, relative_to=relative_to)
        if baked is not None:
            report["retarget"] = baked
    clip, before, after = compensate(asset.skeleton, clip, compensation)
    report.update({"compensation": compensation, "before": before.as_dict(), "after": after.as_dict()})
    return replace(asset, animations=(clip,)), report


def _check_rate(rate: float) -> None:
    if not MIN_VIDEO_FPS <= rate <= MAX_VIDEO_FPS:
        raise UsageError(f"--fps {rate:g} is outside {MIN_VIDEO_FPS:g}..{MAX_VIDEO_FPS:g}, the paper's playback range")


def pick_clip(asset: Asset, clip: str | int | None) -> Asset:
    """Keep only one of ``asset``'s clips, by name or index (``None`` keeps them all).

    Example
    -------
    >>> from toolkit.creation import humanoid, wave_motion
    >>> from dataclasses import replace
    >>> figure = replace(humanoid(), animations=(wave_motion(seconds=1.0),))
    >>> [c.name for c in pick_clip(figure, "wave").animations]
    ['wave']
    """
    if clip is None:
        return asset
    names = [c.name for c in asset.animations]
    if isinstance(clip, int):
        if not -len(names) <= clip < len(names):
            raise UsageError(f"clip {clip} does not exist: the input has {len(names)} clip(s)")
        return replace(asset, animations=(asset.animations[clip],))
    if clip not in names:
        raise UsageError(f"no clip named {clip!r}; the input has {', '.join(map(repr, names)) or 'none'}")
    return replace(asset, animations=(asset.animations[names.index(clip)],))


def convert(input: str | os.PathLike[str], output: str | os.PathLike[str] | Sequence[str | os.PathLike[str]], *,
            motion: str | os.PathLike[str] | None = None, fps: float | None = None,
            compensation: str | None = None, clip: str | int | None = None, strict: bool = False,
            max_influences: int = 4, embed: bool = False, validate: bool = False,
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
        Pelvis compensation of the motion (default foot-lock); only with ``motion``.
    clip : str or int, optional
        Keep only this clip of the input (by name or index), when there is no motion.
    strict : bool
        Fail on weights that do not sum to 1, and on any validation error before writing.
    max_influences : {4, 8}
        Influences per vertex (glTF writes 4 or 8).
    embed : bool
        ``.gltf``: embed the buffer as a data URI.
    validate : bool
        Read every output back and validate it (:func:`toolkit.validation.validate_file`);
        the findings are in the report, nothing is raised for them.
    **read_options
        Reader options, e.g. ``geometry=``, ``scale=``, ``rest=`` for Poser figures.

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
    asset = io.read(input, fps=None if motion else fps, strict=strict, max_influences=max_influences,
                    **read_options)
    drift = None
    if motion is not None:
        asset, drift = apply_motion(asset, Path(motion), fps=fps, compensation=compensation or "foot-lock")
    elif compensation is not None:
        raise UsageError("--compensation needs --motion")
    else:
        asset = pick_clip(asset, clip)
    if strict:
        report = validate_asset(asset)
        if not report.ok:
            raise ValidationError("; ".join(str(f) for f in report.errors), path=input)
    checked: list[FileResult] = []
    for out in outputs:
        io.write(asset, out, max_influences=max_influences, embed=embed)
        if validate:
            from .validation import validate_file

            checked.append(validate_file(out, max_influences=max_influences))
    seconds = time.perf_counter() - start
    return ConversionReport(input=input, outputs=outputs, asset=asset, seconds=seconds,
                            sizes=[o.stat().st_size for o in outputs], drift=drift, validation=checked)
