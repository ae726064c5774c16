"""Draco-compressed copies of glTF binaries, made at test time by glTF-Transform with Google's Draco encoder
(the npm packages in tests/node's lockfile; ``tests/node/draco.mjs``)."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

NODE_DIR = Path(__file__).resolve().parent / "node"


def compress(source: Path, target: Path) -> Path:
    """``target``: ``source`` with every mesh primitive Draco-compressed (KHR_draco_mesh_compression, required,
    glTF-Transform's default quantization: 14 bits positions, 10 normals, 12 texture coordinates, 12 generic: joints and weights).
    Skips the test when Node or the packages are missing."""
    node = shutil.which("node")
    if node is None:
        pytest.skip("Node.js is not installed; glTF-Transform's Draco encoder runs on it")
    if not (NODE_DIR / "node_modules" / "draco3dgltf").is_dir():
        pytest.skip("draco3dgltf is not installed: run `make test` (it runs `npm ci` in tests/node)")
    result = subprocess.run([node, str(NODE_DIR / "draco.mjs"), str(source), str(target)], capture_output=True,
                            text=True, check=False, timeout=300)
    assert result.returncode == 0, result.stderr
    return target
