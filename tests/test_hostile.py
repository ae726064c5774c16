"""The hostile-input corpus (tests/hostile/): every case within its time and memory budget, with a clean result.

The corpus is generated into a temporary folder (a few MB, large inputs compressed or sparse) and run
by tests/hostile/run_corpus.py in a fresh interpreter that forks one child per case; see docs/security.md.
"""
import json
import subprocess
import sys
from pathlib import Path

HOSTILE = Path(__file__).parent / "hostile"
sys.path.insert(0, str(HOSTILE))

from make_corpus import build  # noqa: E402

#: Every class of attack the corpus must hold at least one case of.
KINDS = {"outside-root", "limit", "linear-time", "stride", "overwrite", "clean-error", "warning-flood"}


def test_hostile_corpus(tmp_path):
    cases = build(tmp_path)
    assert KINDS <= {c.kind for c in cases}
    assert sum(p.stat().st_blocks * 512 for p in tmp_path.rglob("*") if p.is_file()) < 20e6
    run = subprocess.run([sys.executable, str(HOSTILE / "run_corpus.py"), str(tmp_path), "--json"],
                         capture_output=True, text=True, timeout=900)
    assert run.returncode in (0, 1), run.stderr[-2000:]
    results = json.loads(run.stdout)
    assert len(results) == len(cases)
    failed = [f"{r['name']}: {'; '.join(r['problems'])}" for r in results if r["problems"]]
    assert not failed, "\n".join(failed)


def test_corpus_checks_can_fail(tmp_path):
    """The runner catches what it claims to: a leaked marker, a changed input, a wrong exit code."""
    import run_corpus

    folder = tmp_path / "c"
    for sub in ("asset", "out", "outside"):
        (folder / sub).mkdir(parents=True)
    (folder / "asset" / "in.txt").write_text("x")
    before = run_corpus._digest(folder / "asset")
    (folder / "asset" / "in.txt").write_text("changed")
    (folder / "out" / "o.glb").write_bytes(b"..." + run_corpus.MARKER.encode())
    (folder / ".stderr").write_text("toolkit convert: error: a\ntoolkit convert: error: b\nTraceback\n")
    (folder / ".stdout").write_text("")
    problems = run_corpus._check({"exit_codes": [0], "argv": []}, folder, 2, 0.1, 10, before, False)
    text = "; ".join(problems)
    for expected in ("exit 2", "traceback", "lines of error", "input files changed", "left outputs", "marker"):
        assert expected in text, text
