"""``toolkit batch``: convert and validate many assets, locally or on a Dask cluster."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..batch import REPORTERS, batch_summary, jobs_from_folder, jobs_from_manifest, run_batch
from ..errors import UsageError
from ..io import write_files_atomically


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("batch", help="convert (and validate) a manifest or a folder of assets",
                       description="Convert every asset of a manifest (CSV or JSON) or a folder. Outputs whose "
                                   "inputs and options have not changed are skipped; failures are collected. "
                                   "Exit 1 if any asset failed.")
    p.add_argument("source", type=Path, metavar="MANIFEST|FOLDER")
    p.add_argument("--to", default=None, metavar="FORMATS", help="comma-separated output formats, e.g. glb,usdc")
    p.add_argument("--motion", type=Path, help="for a folder: the motion to put on every figure")
    p.add_argument("--fps", type=float)
    p.add_argument("--compensation", choices=("none", "paper", "foot-lock"))
    p.add_argument("--max-influences", type=int, choices=(4, 8), default=4)
    p.add_argument("--validate", action="store_true", help="validate every output; errors fail the asset")
    p.add_argument("--out", type=Path, default=Path("out/batch"), help="output folder (default out/batch)")
    p.add_argument("--workers", type=int, help="processes (default: the machine's cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="'local' for a Dask LocalCluster, or a Dask scheduler address (tcp://HOST:8786)")
    p.add_argument("--report", choices=tuple(REPORTERS), default="text")
    p.add_argument("-o", "--output", type=Path, metavar="REPORT", help="write the report here")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.source.is_dir():
        if not args.to:
            raise UsageError("--to FORMATS is needed for a folder")
        jobs = jobs_from_folder(args.source, formats=args.to, motion=str(args.motion) if args.motion else None,
                                validate=args.validate, fps=args.fps, compensation=args.compensation,
                                max_influences=args.max_influences, exclude=args.out)
    else:
        jobs = jobs_from_manifest(args.source, formats=args.to, validate=args.validate)
    if not jobs:
        raise UsageError(f"no assets to convert in {args.source}")
    interactive = sys.stderr.isatty()

    def progress(done: int, total: int, result) -> None:
        if interactive:
            bar = "#" * int(30 * done / total)
            sys.stderr.write(f"\r[{bar:30s}] {done}/{total} {result.status:8s}")
            if done == total:
                sys.stderr.write("\n")

    results = run_batch(jobs, args.out, workers=args.workers, scheduler=args.scheduler, progress=progress)
    text = REPORTERS[args.report](results)
    if args.output:
        write_files_atomically({args.output: text.encode()})
        print(f"wrote {args.output}")
    else:
        sys.stdout.write(text)
    return 1 if batch_summary(results)["failed"] else 0
