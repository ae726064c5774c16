"""Resource limits on what one asset may hold; each can be raised with an environment variable.

| limit | default | variable |
|---|---|---|
| vertices per mesh | 20,000,000 | ``TOOLKIT_MAX_VERTICES`` |
| joints per skeleton | 10,000 | ``TOOLKIT_MAX_JOINTS`` |
| frames per clip | 1,000,000 | ``TOOLKIT_MAX_FRAMES`` |
| decompressed Poser file (``.crz``) | 256 MiB | ``TOOLKIT_MAX_DECOMPRESSED_BYTES`` |
| glTF file and buffers | 2 GiB | (``toolkit.io.gltf.MAX_BUFFER_BYTES``) |
| OBJ file | 1 GiB | (``toolkit.io.obj.MAX_OBJ_BYTES``) |
| FBX file, nodes, samples | 2 GiB, 200,000, 50,000,000 | (``toolkit.io.fbx.MAX_FBX_*``) |
"""
from __future__ import annotations

import os

_DEFAULTS = {"vertices": 20_000_000, "joints": 10_000, "frames": 1_000_000,
             "decompressed_bytes": 256 * 1024 * 1024}


def limit(name: str) -> int:
    """The limit called ``name`` (``vertices``, ``joints``, ``frames``, ``decompressed_bytes``)."""
    value = os.environ.get(f"TOOLKIT_MAX_{name.upper()}")
    if value:
        try:
            return int(value)
        except ValueError:
            pass
    return _DEFAULTS[name]
