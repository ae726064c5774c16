"""Validating asset files for CI: read raw, run every check, report in text, JSON, JUnit or GitHub form.

This module ties the readers (in raw mode, so defects are reported rather
than repaired) to :mod:`toolkit.ops.validate`; ``toolkit validate`` is a thin
CLI over it.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Callable, Iterable, Sequence
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from . import io
from .errors import ToolkitError
from .model import Skin
from .ops.validate import DEFAULT_WEIGHT_TOLERANCE, Finding, validate_asset

#: The Khronos glTF-Validator sums a vertex's weights in float32 and allows 2e-7 per non-zero weight
#: (gltf-validator 2.0.0-dev.3.10); a fixed 1.2e-7 flagged Blender's 6-influence exports it accepts.
GLTF_WEIGHT_TOLERANCE = 2e-7
TRACK_EXTENSIONS = (".csv", ".json", ".pz2", ".p2z")
SEVERITIES = ("error", "warning", "info")


@dataclass
class FileResult:
    """The outcome of validating one file."""

    path: str
    format: str
    findings: list[Finding] = field(default_factory=list)
    error: str | None = None   # the file could not be read
    seconds: float = 0.0

    @property
    def errors(self) -> int:
        return sum(f.severity == "error" for f in self.findings)

    @property
    def warnings(self) -> int:
        return sum(f.severity == "warning" for f in self.findings)


def validatable_extensions() -> tuple[str, ...]:
    """Every extension ``toolkit validate`` reads."""
    return tuple(sorted(set(e for e, f in io.formats().items() if f.reader) | set(TRACK_EXTENSIONS)))


def collect_files(paths: Iterable[str | os.PathLike[str]]) -> list[Path]:
    """Files to validate: the paths given, folders searched recursively for readable extensions."""
    exts: tuple[str, ...] = ()
    out: list[Path] = []
    for raw in paths:
        path = Path(raw)
        if path.is_dir():
            exts = exts or validatable_extensions()   # loads every format module: only for folders
            out += sorted(p for p in path.rglob("*") if p.is_file() and p.suffix.lower() in exts
                          and not any(part.startswith(".") for part in p.relative_to(path).parts))
        else:
            out.append(path)
    return out


def _validate_tracks(path: Path) -> list[Finding]:
    """Track files are video-derived: their frame rate must be 24..30; they are baked on the canonical skeleton."""
    from .canonical import canonical_skeleton
    from .io.tracks import read_tracks
    from .ops.bake import bake_tracks
    from .ops.validate import validate_animation

    tracks = read_tracks(path)
    clip = bake_tracks(canonical_skeleton(), tracks, name=path.stem)
    return validate_animation(canonical_skeleton(), clip, video_fps=True)


def validate_file(path: str | os.PathLike[str], *, max_influences: int | None = None,
                  weight_tolerance: float | None = None, rules: Sequence[str] | None = None,
                  spatial: bool = True, allow: Sequence[str | os.PathLike[str]] = (),
                  skip_outside: bool = False) -> FileResult:
    """Validate one file; never raises for bad input (an unreadable file gives ``error``).

    References to files outside the file's folder (and ``allow``) are not followed: each is an
    ``ASSET_OUTSIDE_ROOT`` finding, an error (a warning with ``skip_outside``).
    """
    from . import safety

    path = Path(path)
    start = time.perf_counter()
    with safety.session(allow, skip_outside=True) as session:
        result = _validate_file(path, max_influences=max_influences, weight_tolerance=weight_tolerance,
                                spatial=spatial)
    severity = "warning" if skip_outside else "error"
    outside = [Finding(safety.OUTSIDE_CODE, severity, f"{ref.where}: {ref.target} is outside the asset's folder "
                       f"(not read)", location=ref.source) for ref in session.outside]
    if outside and result.error is None:
        result.findings = outside + result.findings
    if rules:
        result.findings = [f for f in result.findings if any(f.code.startswith(r.upper()) for r in rules)]
    result.seconds = time.perf_counter() - start
    return result


def _validate_file(path: Path, *, max_influences: int | None, weight_tolerance: float | None,
                   spatial: bool) -> FileResult:
    from .safety import OUTSIDE_CODE, OutsideRootError

    ext = path.suffix.lower()
    result = FileResult(path=str(path), format=ext.lstrip("."))
    try:
        if not path.is_file():
            raise ToolkitError("no such file", path=path)
        if ext in TRACK_EXTENSIONS:
            findings = _validate_tracks(path)
        else:
            gltf = ext in (".glb", ".gltf")
            tolerance = weight_tolerance if weight_tolerance is not None else (
                GLTF_WEIGHT_TOLERANCE if gltf else DEFAULT_WEIGHT_TOLERANCE)
            asset = io.read(path, raw=True)
            findings = list(validate_asset(asset, max_influences=max_influences, tolerance=tolerance,
                                           spatial=spatial,
                                           per_influence=gltf and weight_tolerance is None).findings)
    except OutsideRootError as exc:  # a reference the file cannot be read without
        findings = [Finding(OUTSIDE_CODE, "error", exc.message, location=exc.where or "")]
    except ToolkitError as exc:
        result.error = str(exc)
        findings = []
    except (ValueError, IndexError, KeyError, TypeError, AttributeError, OverflowError, UnicodeError,
            RecursionError, MemoryError) as exc:
        # Malformed input no reader anticipated: this file is unreadable, the others still get their result.
        result.error = f"{path}: malformed file ({type(exc).__name__}: {exc})"
        findings = []
    result.findings = findings
    return result


def validate_files(paths: Sequence[Path], *, workers: int | None = None,
                   progress: Callable[[int, int, FileResult], None] | None = None, **options) -> list[FileResult]:
    """Validate many files, in parallel processes when there are several; results in input order."""
    workers = workers or min(len(paths), os.cpu_count() or 1)
    if len(paths) <= 1 or workers <= 1:
        serial: list[FileResult] = []
        for k, p in enumerate(paths):
            serial.append(validate_file(p, **options))
            if progress:
                progress(k + 1, len(paths), serial[-1])
        return serial
    from concurrent.futures import ProcessPoolExecutor   # imported here: one file needs no process pool

    results: list[FileResult | None] = [None] * len(paths)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(validate_file, p, **options): k for k, p in enumerate(paths)}
        done = 0
        from concurrent.futures import as_completed

        for future in as_completed(futures):
            k = futures[future]
            results[k] = result = future.result()
            done += 1
            if progress:
                progress(done, len(paths), result)
    return [r for r in results if r is not None]


# --- repair ----------------------------------------------------------------------------

def fix_file(path: str | os.PathLike[str], out: str | os.PathLike[str], *, max_influences: int = 4) -> list[str]:
    """Write a repaired copy of ``path`` to ``out`` and say what changed (the input is never touched).

    Repairs: weights normalized to sum 1, pruned to ``max_influences``, sorted,
    repeated joints merged, unused slots set to joint 0 weight 0, negative and
    NaN weights dropped; quaternions made sign-continuous (on writing).
    """
    from .model import Skin
    from .ops.weights import compact_influences
    from .transforms import make_sign_continuous

    path, out = Path(path), Path(out)
    if path.resolve() == out.resolve():
        raise ToolkitError("--fix must write to another file than its input", path=out)
    asset = io.read(path, raw=True)
    changes: list[str] = []
    skins: list[Skin | None] = []
    for mesh, skin in zip(asset.meshes, asset.skins):
        if skin is None:
            skins.append(None)
            continue
        w = np.nan_to_num(skin.weights, nan=0.0, posinf=0.0, neginf=0.0)
        dropped = int(np.sum((skin.weights < 0) | ~np.isfinite(skin.weights)))
        w = np.where(w < 0, 0.0, w)
        sums = w.sum(axis=1)
        empty = sums <= 0
        idx = skin.joint_indices.copy()
        if np.any(empty):  # give a vertex with no weight to its first listed joint
            w[empty, 0] = 1.0
            changes.append(f"mesh {mesh.name!r}: {int(empty.sum())} vertices had no weight; now fully on their first joint")
        fixed = compact_influences(Skin(joint_indices=idx, weights=w, geom_bind=skin.geom_bind, method=skin.method),
                                   max_influences=max_influences, normalize=True)
        renormalized = int(np.sum(np.abs(sums - 1) > DEFAULT_WEIGHT_TOLERANCE))
        if renormalized:
            changes.append(f"mesh {mesh.name!r}: normalized the weights of {renormalized} vertices")
        if dropped:
            changes.append(f"mesh {mesh.name!r}: dropped {dropped} negative or NaN weights")
        pruned = int(np.sum(np.count_nonzero(w, axis=1) > max_influences))
        if pruned:
            changes.append(f"mesh {mesh.name!r}: pruned {pruned} vertices to {max_influences} influences")
        skins.append(fixed)
    clips = []
    for clip in asset.animations:
        continuous = make_sign_continuous(clip.rotations, axis=0)
        flips = int(np.sum(np.any(continuous != clip.rotations, axis=-1)))
        if flips:
            changes.append(f"animation {clip.name!r}: made {flips} quaternion samples sign-continuous")
        clips.append(replace(clip, rotations=continuous))
    from .model import Asset

    repaired = Asset(skeleton=asset.skeleton, meshes=asset.meshes, skins=tuple(skins), animations=tuple(clips),
                     metadata={k: v for k, v in asset.metadata.items() if k != "findings"})
    io.write(repaired, out, max_influences=max_influences)
    return changes or ["nothing to repair"]


# --- reports ---------------------------------------------------------------------------

def summary(results: Sequence[FileResult]) -> dict:
    return {"files": len(results), "errors": sum(r.errors for r in results),
            "warnings": sum(r.warnings for r in results), "unreadable": sum(r.error is not None for r in results)}


def report_json(results: Sequence[FileResult]) -> str:
    """The JSON report (``schemas/validation-report.schema.json``)."""
    doc = {"format": "toolkit-validation-report", "version": 1, "summary": summary(results), "files": [
        {"path": r.path, "format": r.format, "seconds": round(r.seconds, 4), "error": r.error,
         "findings": [{**asdict(f), "indices": list(f.indices)} for f in r.findings]} for r in results]}
    return json.dumps(doc, indent=2) + "\n"


def report_text(results: Sequence[FileResult], *, show_info: bool = False) -> str:
    lines = []
    for r in results:
        if r.error:
            lines.append(f"{r.path}: cannot be read: {r.error}")
            continue
        shown = [f for f in r.findings if show_info or f.severity != "info"]
        status = "ok" if not r.errors else f"{r.errors} error(s)"
        lines.append(f"{r.path}: {status}, {r.warnings} warning(s) ({r.seconds:.2f} s)")
        width = max((len(f.code) for f in shown), default=0)
        for f in shown:
            where = f" [{f.location}]" if f.location else ""
            at = ""
            if f.indices:
                more = f" +{f.count - len(f.indices)} more" if f.count > len(f.indices) else ""
                at = f" at {', '.join(map(str, f.indices))}{more}"
            lines.append(f"  {f.severity:7s} {f.code:{width}s}{where} {f.message}{at}")
    s = summary(results)
    lines.append(f"{s['files']} file(s): {s['errors']} error(s), {s['warnings']} warning(s), "
                 f"{s['unreadable']} unreadable")
    return "\n".join(lines) + "\n"


def report_junit(results: Sequence[FileResult]) -> str:
    """JUnit XML: one test suite per file, one test case per check code (a failure per error)."""
    s = summary(results)
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<testsuites name="toolkit validate" tests="{max(1, sum(max(1, len(r.findings)) for r in results))}" '
           f'failures="{s["errors"]}" errors="{s["unreadable"]}">']
    for r in results:
        by_code: dict[str, list[Finding]] = {}
        for f in r.findings:
            by_code.setdefault(f.code, []).append(f)
        cases = []
        if r.error:
            cases.append(f'    <testcase classname={quoteattr(r.path)} name="read"><error message={quoteattr(r.error)}/>'
                         f'</testcase>')
        elif not by_code:
            cases.append(f'    <testcase classname={quoteattr(r.path)} name="all checks" time="{r.seconds:.4f}"/>')
        for code, items in by_code.items():
            body = "".join(f"{escape(str(f))}\n" for f in items)
            failed = [f for f in items if f.severity == "error"]
            inner = (f'<failure message={quoteattr(str(failed[0]))}>{body}</failure>' if failed
                     else f"<system-out>{body}</system-out>")
            cases.append(f'    <testcase classname={quoteattr(r.path)} name={quoteattr(code)}>{inner}</testcase>')
        errors = sum(len([f for f in v if f.severity == "error"]) > 0 for v in by_code.values())
        out.append(f'  <testsuite name={quoteattr(r.path)} tests="{max(1, len(cases))}" failures="{errors}" '
                   f'errors="{int(r.error is not None)}" time="{r.seconds:.4f}">')
        out += cases
        out.append("  </testsuite>")
    out.append("</testsuites>")
    return "\n".join(out) + "\n"


def report_github(results: Sequence[FileResult]) -> str:
    """GitHub Actions workflow commands (``::error file=...::message``), infos left out."""
    lines = []
    for r in results:
        if r.error:
            lines.append(f"::error file={r.path},title=unreadable::{_gh(r.error)}")
        for f in r.findings:
            if f.severity == "info":
                continue
            level = "error" if f.severity == "error" else "warning"
            lines.append(f"::{level} file={r.path},title={f.code}::{_gh(str(f))}")
    return "\n".join(lines) + ("\n" if lines else "")


def _gh(text: str) -> str:
    return text.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")


REPORTERS = {"text": report_text, "json": report_json, "junit": report_junit, "github": report_github}
