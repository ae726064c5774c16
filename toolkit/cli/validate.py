"""``toolkit validate``: check rigged assets for CI (exit 1 on errors, 2 on unreadable files)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import UsageError, WriteError
from ..validation import REPORTERS, collect_files, fix_file, report_text, summary, validate_files


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("validate", help="check rigged assets (weights, skeleton, animation, format rules)",
                       description="Check assets in every format the toolkit reads; folders are searched "
                                   "recursively. Exit 0 without errors, 1 with errors, 2 when a file cannot be read.")
    p.add_argument("files", nargs="+", type=Path, metavar="FILE")
    p.add_argument("--format", choices=tuple(REPORTERS), default="text")
    p.add_argument("-o", "--output", type=Path, metavar="REPORT", help="write the report here instead of stdout")
    p.add_argument("--max-influences", type=int, metavar="K", help="flag vertices with more influences")
    p.add_argument("--weight-tolerance", type=float, metavar="E",
                   help="allowed |sum - 1| (default: 2e-7 per non-zero weight for glTF, as the Khronos validator; "
                        "1e-5 otherwise)")
    p.add_argument("--rules", nargs="+", metavar="CODE", help="only these check codes (prefixes, e.g. SKIN_ ANIM_)")
    p.add_argument("--no-spatial", action="store_true", help="skip the far-joint and asymmetry checks")
    p.add_argument("--warnings-as-errors", action="store_true", help="fail on warnings too")
    p.add_argument("--fix", type=Path, metavar="OUT",
                   help="write a repaired copy (one input file) and list each change; the input is not touched")
    p.add_argument("--jobs", type=int, help="parallel processes (default: the machine's cores)")
    p.add_argument("--show-info", action="store_true", help="list info findings in the text report")
    from .safety_options import add_safety_options

    add_safety_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    files = collect_files(args.files)
    if not files:
        raise UsageError("no files to validate")
    if args.fix is not None:
        if len(files) != 1:
            raise UsageError("--fix takes exactly one input file")
        for change in fix_file(files[0], args.fix, max_influences=args.max_influences or 4):
            print(f"{files[0]}: {change}")
        print(f"wrote {args.fix}")
        files = [args.fix]
    interactive = sys.stderr.isatty() and len(files) > 1

    def progress(done: int, total: int, _result) -> None:
        if interactive:
            bar = "#" * int(30 * done / total)
            sys.stderr.write(f"\rvalidating [{bar:30s}] {done}/{total}")
            if done == total:
                sys.stderr.write("\n")

    results = validate_files(files, workers=args.jobs, progress=progress, max_influences=args.max_influences,
                             weight_tolerance=args.weight_tolerance, rules=args.rules, spatial=not args.no_spatial,
                             allow=tuple(str(a) for a in args.allow_path), skip_outside=args.skip_outside)
    text = report_text(results, show_info=args.show_info) if args.format == "text" else REPORTERS[args.format](results)
    if args.output:
        from ..io import write_files_atomically

        try:
            write_files_atomically({args.output: text.encode("utf-8")})
        except WriteError:
            raise
        print(f"wrote {args.output}")
    else:
        sys.stdout.write(text)
    totals = summary(results)
    if totals["unreadable"]:
        return 2
    if totals["errors"] or (args.warnings_as_errors and totals["warnings"]):
        return 1
    return 0
