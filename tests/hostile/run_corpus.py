"""Run the hostile corpus: every case in a child process with a time and memory budget, then check it.

    python tests/hostile/run_corpus.py CORPUS [--jobs N] [--json]

The toolkit is imported once; each case runs in a forked child (a few milliseconds instead of an
interpreter start-up), in its case folder, with its output streams in files. The parent measures
the child's wall time and peak resident memory (``wait4``'s ``ru_maxrss``, which includes the
interpreter the child inherits) and kills it at the time limit; an address-space limit stops a
runaway child before it can hurt the machine. Exit status 0 when every case passed.

Checks per case: exit code one of the case's, within 10 s of CPU time and 1 GiB peak, at most one line of
error, no traceback, no output (nor temporary file) left when the command failed, no input file
changed, and the marker of the outside files in no output (nor in what was printed) unless the
case allows the outside folder.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import resource
import signal
import sys
import time
from pathlib import Path

#: CPU seconds a case may take (the machine may be shared: wall time is reported, and a case is
#: killed after WALL_LIMIT seconds in any case).
TIME_LIMIT = 10.0
WALL_LIMIT = 60.0
MEMORY_LIMIT = 1024 ** 3
#: Address space a child may map (a guard for the machine; the 1 GiB check is on resident memory).
ADDRESS_SPACE = 6 * 1024 ** 3

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from make_corpus import MARKER  # noqa: E402


def _digest(folder: Path) -> dict[str, str]:
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_symlink():
            out[str(p)] = "link:" + os.readlink(p)
        elif p.is_file():
            h = hashlib.sha256()
            with open(p, "rb") as handle:  # sparse files: hash the size and the first megabyte
                h.update(handle.read(1 << 20))
            out[str(p)] = f"{p.stat().st_size}:{h.hexdigest()}"
    return out


def _child(case: dict, folder: Path) -> None:
    """In the forked child: limits, streams to files, run the CLI, exit with its code."""
    from toolkit.cli import main

    try:
        resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))
        used = resource.getrusage(resource.RUSAGE_SELF)
        cpu = int(used.ru_utime + used.ru_stime + TIME_LIMIT) + 1
        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 1))
    except (ValueError, OSError):
        pass
    os.chdir(folder)
    for fd, name in ((1, ".stdout"), (2, ".stderr")):
        handle = os.open(folder / name, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(handle, fd)
        os.close(handle)
    os.environ.update(case.get("env") or {})
    code = 99
    try:
        code = main(case["argv"])
    except BaseException:  # noqa: BLE001 - a crash must show as one
        import traceback

        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code if isinstance(code, int) else 98)


def _check(case: dict, folder: Path, code: int, cpu: float, peak: int, before: dict, timed_out: bool) -> list[str]:
    problems = []
    out = (folder / ".stdout").read_text(errors="replace") if (folder / ".stdout").exists() else ""
    err = (folder / ".stderr").read_text(errors="replace") if (folder / ".stderr").exists() else ""
    if timed_out or cpu > TIME_LIMIT or code == -signal.SIGXCPU:
        problems.append(f"did not end within {TIME_LIMIT:g} s of CPU time ({cpu:.1f} s)")
    elif code not in case["exit_codes"]:
        problems.append(f"exit {code}, expected {case['exit_codes']}: {err.strip()[-300:]}")
    if peak > MEMORY_LIMIT:
        problems.append(f"peak memory {peak / 1e6:.0f} MB > {MEMORY_LIMIT / 1e6:.0f} MB")
    if "Traceback" in out + err or "internal error" in out + err:
        problems.append(f"traceback or internal error: {(err or out).strip()[-300:]}")
    error_lines = [line for line in err.splitlines() if "error" in line.lower() and "WARNING" not in line]
    if len(error_lines) > 1:
        problems.append(f"{len(error_lines)} lines of error on stderr")
    if len(err.splitlines()) > 10:
        problems.append(f"{len(err.splitlines())} lines on stderr (a flood of warnings?)")
    if case.get("stdout") and not re.search(case["stdout"], out):
        problems.append(f"stdout does not match {case['stdout']!r}: {out.strip()[-300:]}")
    if case.get("stderr") and not re.search(case["stderr"], err):
        problems.append(f"stderr does not match {case['stderr']!r}: {err.strip()[-300:]}")
    after = _digest(folder / "asset")
    created = sorted(set(after) - set(before))
    changed = sorted(p for p in before if after.get(p) != before[p])
    if changed:
        problems.append(f"input files changed: {changed[:3]}")
    outputs = [p for p in (folder / "out").rglob("*") if p.is_file()] + [Path(p) for p in created]
    if code != 0 and outputs:
        problems.append(f"a failed command left outputs: {[str(p) for p in outputs[:3]]}")
    leftovers = [p for p in outputs if p.name.startswith(".") and p.name.endswith(".tmp")]
    if leftovers:
        problems.append(f"temporary files left: {leftovers[:3]}")
    if not case.get("marker_allowed"):
        marker = MARKER.encode()
        for p in outputs:
            if marker in p.read_bytes():
                problems.append(f"the outside marker is in the output {p}")
        if MARKER in out + err:
            problems.append("the outside marker was printed")
    return problems


def run(corpus: Path, jobs: int = 2) -> list[dict]:
    """Run every case of ``corpus`` (``make_corpus.build``'s folder); one result dict per case."""
    import toolkit.cli  # noqa: F401 - imported once, inherited by every child
    from toolkit.cli import build_parser

    build_parser()  # the subcommand modules, imported before forking
    cases = json.loads((corpus / "cases.json").read_text())
    pending = list(cases)
    running: dict[int, tuple[dict, float, dict]] = {}
    results = []
    while pending or running:
        while pending and len(running) < jobs:
            case = pending.pop(0)
            folder = corpus / case["name"]
            before = _digest(folder / "asset")
            sys.stdout.flush()
            sys.stderr.flush()
            pid = os.fork()
            if pid == 0:
                _child(case, folder)
            running[pid] = (case, time.perf_counter(), before)
        pid, status, usage = os.wait4(-1, os.WNOHANG)
        now = time.perf_counter()
        if pid == 0:
            for child, (case, start, _) in list(running.items()):
                if now - start > WALL_LIMIT:
                    os.kill(child, signal.SIGKILL)
                    case["_timed_out"] = True
            time.sleep(0.005)
            continue
        case, start, before = running.pop(pid)
        seconds = now - start
        code = os.waitstatus_to_exitcode(status)
        peak = usage.ru_maxrss * 1024
        cpu = usage.ru_utime + usage.ru_stime
        folder = corpus / case["name"]
        problems = _check(case, folder, code, cpu, peak, before, bool(case.get("_timed_out")))
        results.append({"name": case["name"], "kind": case["kind"], "exit": code, "seconds": round(seconds, 3),
                        "cpu_seconds": round(cpu, 3), "peak_mb": round(peak / 1e6, 1), "problems": problems})
    order = {c["name"]: k for k, c in enumerate(cases)}
    return sorted(results, key=lambda r: order[r["name"]])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("corpus", type=Path)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    args = p.parse_args(argv)
    start = time.perf_counter()
    results = run(args.corpus, args.jobs)
    if args.json:
        print(json.dumps(results))
    else:
        for r in results:
            status = "ok  " if not r["problems"] else "FAIL"
            print(f"{status} {r['name']:42s} exit {r['exit']}  {r['seconds']:6.2f} s  cpu {r['cpu_seconds']:5.2f} s  "
                  f"{r['peak_mb']:7.1f} MB  "
                  f"{'; '.join(r['problems'])}")
        print(f"{len(results)} cases, {sum(bool(r['problems']) for r in results)} failed, "
              f"{time.perf_counter() - start:.1f} s")
    return int(any(r["problems"] for r in results))


if __name__ == "__main__":
    sys.exit(main())
