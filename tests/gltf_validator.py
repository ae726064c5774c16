"""Run the Khronos glTF-Validator (npm package from tests/node's lockfile) on files."""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

NODE_DIR = Path(__file__).resolve().parent / "node"


def validate(*paths: Path) -> list[dict]:
    """Validator reports, one per file; skips the test when Node or the package is missing."""
    node = shutil.which("node")
    if node is None:
        pytest.skip("Node.js is not installed; the Khronos glTF-Validator runs on it")
    if not (NODE_DIR / "node_modules" / "gltf-validator").is_dir():
        pytest.skip("gltf-validator is not installed: run `make test` (it runs `npm ci` in tests/node)")
    result = subprocess.run([node, str(NODE_DIR / "validate.mjs"), *map(str, paths)], capture_output=True,
                            text=True, check=False, timeout=300)
    assert result.returncode == 0, result.stderr
    return [json.loads(line) for line in result.stdout.splitlines()]


def problems(report: dict) -> list[str]:
    """Errors and warnings of a report, as readable lines."""
    return [f"{m['code']} {m.get('pointer', '')}: {m['message']}" for m in report["issues"]["messages"]
            if m["severity"] <= 1]


def assert_valid(*paths: Path) -> list[dict]:
    """0 errors and 0 warnings from the Khronos validator for every file."""
    reports = validate(*paths)
    for path, report in zip(paths, reports):
        issues = report["issues"]
        assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, (path, problems(report))
    return reports
