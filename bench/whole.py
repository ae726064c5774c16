"""Whole-process speed: every ``toolkit`` command against the tool a user would run instead.

``python bench/whole.py [--pairs 5] [--scale] [--no-write]``

Each row runs the two commands as whole processes, alternating (A B A B ...), each under
``/usr/bin/time -v`` for its wall time, CPU time (user + system) and peak memory (maximum
resident set size). A row reports the median wall time of each side, the median of the
per-pair ratios (toolkit / alternative) with their spread (min..max), and the median peak
memory. Rows without an alternative have an absolute goal instead. The assets come from
the toolkit's own generator (``bench/assets.py``); PHF rows need ``../shared/real-assets``
(or the folder ``TOOLKIT_SHARED_ASSETS`` names);
the Blender row needs bpy (``make interop``, or ``TOOLKIT_BPY_PYTHON``), the validator row
``tests/node`` (``make test``).

``--scale`` adds the bake at 10k, 50k and 250k vertices x 250 and 1,000 frames, to .npz and
.usdc (one run each: time and peak memory). The table is printed and written into
``docs/performance.md`` between the ``bench/whole.py`` markers.
"""
from __future__ import annotations

import argparse
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

import assets  # noqa: E402

PHF = Path(os.environ.get("TOOLKIT_SHARED_ASSETS", REPO.parent / "shared" / "real-assets")) / "poser" / "PHF-LoRes.cr2"
WAVE = REPO / "fixtures" / "motions" / "wave.csv"
NODE_SCRIPT = REPO / "tests" / "node" / "validate.mjs"
DOC = REPO / "docs" / "performance.md"
BEGIN, END = "<!-- bench/whole.py: begin -->", "<!-- bench/whole.py: end -->"

BAKE_SCRIPT = """import sys
from pxr import Gf, Usd, UsdSkel
stage = Usd.Stage.Open(sys.argv[1])
UsdSkel.BakeSkinning(stage.Traverse(), Gf.Interval(stage.GetStartTimeCode(), stage.GetEndTimeCode()))
stage.Export(sys.argv[2])
"""

BLENDER_SCRIPT = """import sys
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=sys.argv[1])
bpy.ops.wm.usd_export(filepath=sys.argv[2], export_animation=True)
"""


def toolkit_cmd() -> list[str]:
    script = Path(sys.executable).parent / "toolkit"
    return [str(script)] if script.is_file() else [sys.executable, "-m", "toolkit"]


def bpy_python() -> Path | None:
    for candidate in (os.environ.get("TOOLKIT_BPY_PYTHON"), REPO / ".interop-venv" / "bin" / "python",
                      REPO.parent / "interop-venv" / "bin" / "python"):
        if candidate and Path(candidate).is_file():
            return Path(candidate)
    return None


def timed(cmd: list[str], cwd: Path) -> dict:
    """One whole-process run under ``/usr/bin/time -v``: wall s, cpu s, peak MiB (exit status checked)."""
    report = cwd / ".time.txt"
    result = subprocess.run(["/usr/bin/time", "-v", "-o", str(report)] + cmd, cwd=cwd, capture_output=True,
                            text=True)
    text = report.read_text()
    if result.returncode != 0 and "exited with non-zero status 1" not in text:
        raise RuntimeError(f"{' '.join(cmd)} failed ({result.returncode}): {result.stderr[-2000:]}")

    def field(name: str) -> str:
        return re.search(rf"{re.escape(name)}: (.+)", text).group(1).strip()

    wall = 0.0
    for part in field("Elapsed (wall clock) time (h:mm:ss or m:ss)").split(":"):
        wall = wall * 60 + float(part)
    return {"wall": wall, "cpu": float(field("User time (seconds)")) + float(field("System time (seconds)")),
            "peak_mib": int(field("Maximum resident set size (kbytes)")) / 1024}


def pairs(a: list[str], b: list[str] | None, cwd: Path, n: int) -> dict:
    """``n`` alternating runs of ``a`` and ``b`` (a first); medians and the per-pair ratios."""
    runs_a, runs_b = [], []
    timed(a, cwd)                       # warm the file cache once for each side
    if b is not None:
        timed(b, cwd)
    for _ in range(n):
        runs_a.append(timed(a, cwd))
        if b is not None:
            runs_b.append(timed(b, cwd))
    out = {"a": runs_a, "b": runs_b,
           "a_wall": statistics.median(r["wall"] for r in runs_a),
           "a_cpu": statistics.median(r["cpu"] for r in runs_a),
           "a_peak": statistics.median(r["peak_mib"] for r in runs_a)}
    if b is not None:
        ratios = [x["wall"] / y["wall"] for x, y in zip(runs_a, runs_b)]
        cpu_ratios = [x["cpu"] / y["cpu"] for x, y in zip(runs_a, runs_b)]
        out.update({"b_wall": statistics.median(r["wall"] for r in runs_b),
                    "b_cpu": statistics.median(r["cpu"] for r in runs_b),
                    "b_peak": statistics.median(r["peak_mib"] for r in runs_b),
                    "ratio": statistics.median(ratios), "ratio_min": min(ratios), "ratio_max": max(ratios),
                    "cpu_ratio": statistics.median(cpu_ratios)})
    return out


def load_average() -> str:
    try:
        return " ".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "?"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pairs", type=int, default=5, help="alternating pairs per row (default 5)")
    parser.add_argument("--scale", action="store_true", help="add the 10k-250k x 250-1000 frame bake table")
    parser.add_argument("--only", nargs="+", metavar="ROW", help="rows whose name contains one of these words")
    parser.add_argument("--no-write", action="store_true", help="print only; leave docs/performance.md alone")
    parser.add_argument("--out", type=Path, default=REPO / "out" / "bench")
    args = parser.parse_args()
    if not Path("/usr/bin/time").is_file():
        print("needs /usr/bin/time (Debian: apt-get install time)")
        return 2
    # The toolkit's bytecode, as an installed wheel has it (pip compiles on install; usd-core's and
    # bpy's modules are compiled): an editable checkout run with PYTHONDONTWRITEBYTECODE=1 would
    # otherwise compile about 20 modules in every run (0.05-0.1 s of each convert).
    import compileall

    compileall.compile_dir(str(REPO / "toolkit"), quiet=1)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="toolkit-whole-", dir=out))
    figure = assets.figure(out)
    tk = toolkit_cmd()
    py = [sys.executable]
    (work / "bake.py").write_text(BAKE_SCRIPT)
    (work / "blender.py").write_text(BLENDER_SCRIPT)
    rows: list[tuple[str, list[str], list[str] | None, str, str]] = [
        ("toolkit --help", tk + ["--help"], None, "", "under 0.15 s"),
        ("toolkit skeleton", tk + ["skeleton"], None, "", "under 0.15 s"),
        ("bake-points 50k x 250 -> .usdc", tk + ["-q", "bake-points", str(figure["usda"]), "-o", "tk.usdc"],
         py + ["bake.py", str(figure["usda"]), "bake.usdc"], "BakeSkinning script", "<= 0.5x, no more memory"),
        ("bake-points 50k x 250 -> .npz", tk + ["-q", "bake-points", str(figure["usda"]), "-o", "tk.npz"],
         py + ["bake.py", str(figure["usda"]), "bake.usdc"], "BakeSkinning script", "<= 0.3x"),
    ]
    if NODE_SCRIPT.is_file() and shutil.which("node"):
        rows.append(("validate 50k .glb", tk + ["validate", str(figure["glb"]), "--jobs", "1"],
                     ["node", str(NODE_SCRIPT), str(figure["glb"])], "Khronos glTF-Validator", "<= 0.7x"))
    bpy = bpy_python()
    if bpy is not None:
        rows.append(("convert 50k .glb -> .usdc", tk + ["-q", "convert", str(figure["glb"]), "-o", "tk.usdc"],
                     [str(bpy), "blender.py", str(figure["glb"]), str(work / "blender.usdc")],
                     "Blender 4.5 import + export", "<= 0.3x"))
    if PHF.is_file():
        for ext in ("glb", "usdc"):
            rows.append((f"PHF + 8 s wave -> .{ext}", tk + ["-q", "convert", str(PHF), "--motion", str(WAVE),
                                                            "--fps", "25", "-o", f"phf.{ext}"],
                         None, "", "under 0.6 s"))
    if args.only:
        rows = [r for r in rows if any(w in r[0] for w in args.only)]
    lines = [f"Whole processes, {args.pairs} alternating pairs per row (A B A B ...), `/usr/bin/time -v`; "
             f"wall time and peak RSS are medians, the ratio is the median of the per-pair ratios "
             f"(min..max in brackets), CPU = user + system. Python {platform.python_version()}, "
             f"{os.cpu_count()} cores, load average at the start {load_average()}; the toolkit's bytecode "
             f"compiled first, as installed.", "",
             "| job | toolkit | CPU | peak | alternative | wall | CPU | peak | ratio (wall) | ratio (CPU) | goal |",
             "|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---|"]
    print("\n".join(lines))
    for name, a, b, alt, goal in rows:
        r = pairs(a, b, work, args.pairs)
        if b is None:
            line = (f"| {name} | {r['a_wall']:.3f} s | {r['a_cpu']:.2f} s | {r['a_peak']:.0f} MiB | — | | | | | | "
                    f"{goal} |")
        else:
            line = (f"| {name} | {r['a_wall']:.3f} s | {r['a_cpu']:.2f} s | {r['a_peak']:.0f} MiB | {alt} | "
                    f"{r['b_wall']:.3f} s | {r['b_cpu']:.2f} s | {r['b_peak']:.0f} MiB | **{r['ratio']:.2f}** "
                    f"({r['ratio_min']:.2f}..{r['ratio_max']:.2f}) | {r['cpu_ratio']:.2f} | {goal} |")
        lines.append(line)
        print(line, flush=True)
    lines.append("")
    lines.append(f"Load average at the end {load_average()}.")
    if args.scale:
        scale = ["", "Scale: `toolkit bake-points` of a point cloud (4 influences, 56 joints), one whole-process "
                 "run each; peak memory stays near one 64 MiB chunk of frames plus the input.", "",
                 "| vertices | frames | vertex-frames | .npz | peak | .usdc | peak | .usdc size |",
                 "|---:|---:|---:|---:|---:|---:|---:|---:|"]
        print("\n".join(scale))
        for vertices in (10_000, 50_000, 250_000):
            for frames in (250, 1000):
                src = assets.cloud(out, vertices, frames)
                npz = timed(tk + ["-q", "bake-points", str(src), "-o", "scale.npz"], work)
                usd = timed(tk + ["-q", "bake-points", str(src), "-o", "scale.usdc"], work)
                size = (work / "scale.usdc").stat().st_size
                line = (f"| {vertices:,} | {frames:,} | {vertices * frames / 1e6:.1f} M | {npz['wall']:.2f} s | "
                        f"{npz['peak_mib']:.0f} MiB | {usd['wall']:.2f} s | {usd['peak_mib']:.0f} MiB | "
                        f"{size / 2**20:.0f} MiB |")
                scale.append(line)
                print(line, flush=True)
                for f in ("scale.npz", "scale.usdc"):
                    (work / f).unlink(missing_ok=True)
        lines += scale
    shutil.rmtree(work, ignore_errors=True)
    if not args.no_write and DOC.is_file() and not args.only:
        text = DOC.read_text()
        block = "\n".join([BEGIN] + lines + [END])
        if BEGIN in text and END in text:
            text = text[:text.index(BEGIN)] + block + text[text.index(END) + len(END):]
        else:
            text = text.rstrip("\n") + "\n\n## Whole commands: `bench/whole.py`\n\n" + block + "\n"
        DOC.write_text(text)
        print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
