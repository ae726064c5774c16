"""Batch conversion and validation of asset libraries: a local process pool, or a Dask cluster.

A *job* is one input (with an optional motion) converted to one or more
formats, optionally validated. Jobs come from a manifest (CSV or JSON,
``schemas/batch-manifest.schema.json``) or a folder (every readable asset in
it). Each output gets a sidecar ``OUTPUT.toolkit.json`` recording the content
hash of its inputs and options; a job whose outputs all carry the current hash
is skipped, so a batch can be run again after a crash or Ctrl-C and only
redoes what is missing (outputs are written atomically, so nothing half-written
is ever mistaken for done).

Dask: ``scheduler="tcp://HOST:8786"`` submits the same job function to a
running ``dask.distributed`` scheduler; ``scheduler="local"`` starts a
``LocalCluster``. Paths must be visible to the workers (shared storage).
"""
from __future__ import annotations

import csv
import hashlib
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence
from xml.sax.saxutils import quoteattr

from .errors import ReadError, ToolkitError, UsageError

#: Bump when the conversion itself changes, so outputs of an older toolkit are redone.
PIPELINE_VERSION = "toolkit-batch-1"
SIDECAR = ".toolkit.json"


@dataclass(frozen=True)
class Job:
    """One input to convert: its motion, the formats, and the options."""

    input: str
    formats: tuple[str, ...]
    motion: str | None = None
    name: str | None = None          # output stem (default: the input's stem, plus the motion's)
    fps: float | None = None
    compensation: str | None = None
    max_influences: int = 4
    validate: bool = False

    def stem(self) -> str:
        if self.name:
            return self.name
        base = Path(self.input).stem
        return f"{base}-{Path(self.motion).stem}" if self.motion else base

    def outputs(self, out_dir: Path) -> list[Path]:
        return [out_dir / f"{self.stem()}.{fmt.lstrip('.')}" for fmt in self.formats]


@dataclass
class JobResult:
    """What happened to one job."""

    input: str
    outputs: list[str]
    status: str                      # "done", "skipped", "failed"
    seconds: float = 0.0
    error: str | None = None
    validation_errors: int = 0
    findings: list[str] = field(default_factory=list)


def _files_hash(paths: Iterable[str | Path]) -> str:
    digest = hashlib.sha256()
    for path in paths:
        path = Path(path)
        digest.update(str(path.name).encode())
        with open(path, "rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()


def _dependencies(job: Job) -> list[Path]:
    """The files a job reads: the input, its motion, and a Poser figure's geometry."""
    deps = [Path(job.input)]
    if job.motion:
        deps.append(Path(job.motion))
    if Path(job.input).suffix.lower() in (".cr2", ".crz"):
        try:
            from .io.poser import parse_figure, resolve_geometry

            figure = parse_figure(job.input)
            deps.append(resolve_geometry(Path(job.input), figure.geometry))
        except ToolkitError:
            pass  # the job itself will report it
    return deps


def job_hash(job: Job) -> str:
    """Content hash of everything that decides a job's outputs."""
    options = {k: v for k, v in asdict(job).items() if k not in ("input", "motion", "formats")}
    digest = hashlib.sha256(json.dumps([PIPELINE_VERSION, options], sort_keys=True).encode())
    digest.update(_files_hash(_dependencies(job)).encode())
    return digest.hexdigest()


def _up_to_date(outputs: Sequence[Path], digest: str) -> bool:
    for out in outputs:
        sidecar = out.with_name(out.name + SIDECAR)
        if not out.is_file() or not sidecar.is_file():
            return False
        try:
            if json.loads(sidecar.read_text()).get("hash") != digest:
                return False
        except (OSError, json.JSONDecodeError):
            return False
    return True


def run_job(job: Job, out_dir: str) -> JobResult:
    """Convert (and validate) one job; never raises for a bad asset: the result says ``failed``."""
    from .io import write_files_atomically

    start = time.perf_counter()
    out_path = Path(out_dir)
    outputs = job.outputs(out_path)
    result = JobResult(input=job.input, outputs=[str(o) for o in outputs], status="done")
    try:
        digest = job_hash(job)
        if _up_to_date(outputs, digest):
            result.status = "skipped"
            return result
        from .pipeline import convert

        converted = convert(job.input, outputs, motion=job.motion, fps=job.fps, compensation=job.compensation,
                            max_influences=job.max_influences, validate=job.validate)
        for out, checked in zip(outputs, converted.validation):
            result.findings += [f"{out.name}: {f}" for f in checked.findings if f.severity == "error"]
            if checked.error is not None:
                result.findings.append(f"{out.name}: {checked.error}")
        result.validation_errors = converted.validation_errors
        for out in outputs:
            write_files_atomically({out.with_name(out.name + SIDECAR): json.dumps(
                {"hash": digest, "input": job.input, "motion": job.motion, "pipeline": PIPELINE_VERSION},
                indent=1).encode()})
        if result.validation_errors:
            result.status = "failed"
            result.error = f"{result.validation_errors} validation error(s)"
    except ToolkitError as exc:
        result.status, result.error = "failed", str(exc)
    except Exception as exc:  # a bug on one asset must not lose the batch
        result.status, result.error = "failed", f"internal error: {type(exc).__name__}: {exc}"
    result.seconds = time.perf_counter() - start
    return result


# --- building the job list -------------------------------------------------------------

def _parse_formats(value: str | Sequence[str]) -> tuple[str, ...]:
    items = value.split(",") if isinstance(value, str) else list(value)
    formats = tuple(f.strip().lstrip(".").lower() for f in items if f.strip())
    allowed = {"glb", "gltf", "usd", "usda", "usdc", "usdz", "bvh"}
    bad = [f for f in formats if f not in allowed]
    if bad or not formats:
        raise UsageError(f"unknown output format(s) {bad or formats}; choose from {', '.join(sorted(allowed))}")
    return formats


def jobs_from_manifest(path: str | Path, *, formats: Sequence[str] | None = None,
                       validate: bool = False) -> list[Job]:
    """Jobs listed in a CSV or JSON manifest; relative paths are relative to the manifest's folder.

    CSV columns: ``input`` (required), ``motion``, ``name``, ``formats`` (``glb;usdc``),
    ``fps``, ``compensation``, ``max_influences``. JSON: ``{"jobs": [{...same keys...}]}``.
    """
    path = Path(path)
    base = path.parent
    try:
        if path.suffix.lower() == ".json":
            doc = json.loads(path.read_text(encoding="utf-8"))
            rows = doc.get("jobs") if isinstance(doc, dict) else None
            if not isinstance(rows, list):
                raise ReadError('a JSON manifest needs a list "jobs"', path=path)
        else:
            with open(path, newline="", encoding="utf-8") as handle:
                rows = list(csv.DictReader(handle))
    except OSError as exc:
        raise ReadError(f"cannot read: {exc.strerror}", path=path) from exc
    except json.JSONDecodeError as exc:
        raise ReadError(f"invalid JSON: {exc.msg}", path=path, where=f"line {exc.lineno}") from exc
    jobs = []
    for k, row in enumerate(rows):
        where = f"job {k + 1}"
        if not isinstance(row, dict) or not row.get("input"):
            raise ReadError("every job needs an 'input'", path=path, where=where)

        def rel(value: str) -> str:
            return str((base / value) if not Path(value).is_absolute() else Path(value))

        def rel_optional(value: str | None) -> str | None:
            return None if not value else str((base / value) if not Path(value).is_absolute() else Path(value))

        try:
            row_formats = row.get("formats") or formats
            if not row_formats:
                raise UsageError("no output formats: give --to or a 'formats' column")
            if isinstance(row_formats, str):
                row_formats = row_formats.replace(";", ",")
            jobs.append(Job(input=rel(row["input"]), motion=rel_optional(row.get("motion")), name=row.get("name") or None,
                            formats=_parse_formats(row_formats),
                            fps=float(row["fps"]) if row.get("fps") else None,
                            compensation=row.get("compensation") or None,
                            max_influences=int(row.get("max_influences") or 4), validate=validate))
        except (ValueError, UsageError) as exc:
            raise ReadError(str(exc), path=path, where=where) from exc
    return jobs


def jobs_from_folder(folder: str | Path, *, formats: Sequence[str], motion: str | None = None,
                     validate: bool = False, fps: float | None = None, compensation: str | None = None,
                     max_influences: int = 4, exclude: str | Path | None = None) -> list[Job]:
    """One job per readable asset under ``folder`` (recursively), leaving out the ``exclude`` folder (outputs)."""
    from . import io

    chosen = _parse_formats(formats)
    exts = {e for e, f in io.formats().items() if f.reader and e != ".bvh"}
    skip = Path(exclude).resolve() if exclude is not None else None
    files = sorted(p for p in Path(folder).rglob("*") if p.is_file() and p.suffix.lower() in exts
                   and not any(part.startswith(".") for part in p.relative_to(folder).parts)
                   and not (skip is not None and (skip == p.resolve().parent or skip in p.resolve().parents)))
    return [Job(input=str(p), formats=chosen, motion=motion, validate=validate, fps=fps,
                compensation=compensation, max_influences=max_influences) for p in files]


# --- running -----------------------------------------------------------------------------

def run_batch(jobs: Sequence[Job], out_dir: str | Path, *, workers: int | None = None, scheduler: str | None = None,
              progress: Callable[[int, int, JobResult], None] | None = None) -> list[JobResult]:
    """Run every job; results in job order. Failures are collected, never raised.

    Parameters
    ----------
    jobs : sequence of Job
    out_dir : path
        Where outputs go (created).
    workers : int, optional
        Local processes (default: the machine's cores), or workers of a ``local`` cluster.
    scheduler : str, optional
        ``None`` for the local pool, ``"local"`` for a Dask ``LocalCluster``, or a scheduler
        address such as ``"tcp://10.0.0.5:8786"``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = [j.stem() for j in jobs]
    dupes = {n for n in names if names.count(n) > 1}
    if dupes:
        raise UsageError(f"several jobs would write the same outputs: {', '.join(sorted(dupes))} (give them names)")
    workers = workers or os.cpu_count() or 1
    results: list[JobResult | None] = [None] * len(jobs)
    done = 0

    def record(k: int, result: JobResult) -> None:
        nonlocal done
        results[k] = result
        done += 1
        if progress:
            progress(done, len(jobs), result)

    if scheduler is None:
        if workers <= 1 or len(jobs) <= 1:
            for k, job in enumerate(jobs):
                record(k, run_job(job, str(out_dir)))
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                futures = {pool.submit(run_job, job, str(out_dir)): k for k, job in enumerate(jobs)}
                for future in as_completed(futures):
                    record(futures[future], future.result())
    else:
        try:
            from dask.distributed import Client, LocalCluster, as_completed as dask_completed
        except ImportError as exc:
            from .errors import MissingDependencyError

            raise MissingDependencyError("--scheduler needs dask.distributed: pip install 'toolkit[dask]'") from exc
        cluster = None
        if scheduler == "local":
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None)
            client = Client(cluster)
        else:
            client = Client(scheduler)
        try:
            submitted = [client.submit(run_job, job, str(out_dir), pure=False) for job in jobs]
            index = {f.key: k for k, f in enumerate(submitted)}
            for done_future in dask_completed(submitted):
                record(index[done_future.key], done_future.result())
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    return [r for r in results if r is not None]


# --- reports ---------------------------------------------------------------------------

def batch_summary(results: Sequence[JobResult]) -> dict:
    return {"jobs": len(results), "done": sum(r.status == "done" for r in results),
            "skipped": sum(r.status == "skipped" for r in results),
            "failed": sum(r.status == "failed" for r in results),
            "seconds": round(sum(r.seconds for r in results), 3)}


def report_text(results: Sequence[JobResult]) -> str:
    lines = [f"{r.status:8s} {r.input}" + (f": {r.error}" if r.error else "") for r in results]
    s = batch_summary(results)
    lines.append(f"{s['jobs']} job(s): {s['done']} done, {s['skipped']} skipped, {s['failed']} failed")
    return "\n".join(lines) + "\n"


def report_json(results: Sequence[JobResult]) -> str:
    return json.dumps({"format": "toolkit-batch-report", "version": 1, "summary": batch_summary(results),
                       "jobs": [asdict(r) | {"seconds": round(r.seconds, 4)} for r in results]}, indent=2) + "\n"


def report_junit(results: Sequence[JobResult]) -> str:
    s = batch_summary(results)
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<testsuite name="toolkit batch" tests="{s["jobs"]}" failures="{s["failed"]}" '
           f'skipped="{s["skipped"]}">']
    for r in results:
        head = f'  <testcase classname="toolkit batch" name={quoteattr(r.input)} time="{r.seconds:.4f}"'
        if r.status == "failed":
            out.append(f'{head}><failure message={quoteattr(r.error or "failed")}/></testcase>')
        elif r.status == "skipped":
            out.append(f'{head}><skipped message="up to date"/></testcase>')
        else:
            out.append(f"{head}/>")
    out.append("</testsuite>")
    return "\n".join(out) + "\n"


REPORTERS = {"text": report_text, "json": report_json, "junit": report_junit}
