"""Resource limits on what one asset may hold; each can be raised with an environment variable.

Every count, size and duration of an input is checked against these from the
file's header or JSON, before anything is allocated for it (see
``docs/security.md``).

| limit | default | variable |
|---|---|---|
| vertices per mesh (and elements per glTF accessor) | 20,000,000 | ``TOOLKIT_MAX_VERTICES`` |
| joints per skeleton (Poser actors, BVH joints, glTF nodes in a skeleton) | 10,000 | ``TOOLKIT_MAX_JOINTS`` |
| frames per clip (duration x rate) | 1,000,000 | ``TOOLKIT_MAX_FRAMES`` |
| decompressed Poser file (``.crz``) | 256 MiB | ``TOOLKIT_MAX_DECOMPRESSED_BYTES`` |
| statements in a Poser file (morph deltas ``d`` not counted) | 500,000 | ``TOOLKIT_MAX_STATEMENTS`` |
| glTF nodes | 1,000,000 | ``TOOLKIT_MAX_NODES`` |
| glTF file and all its buffers together | 2 GiB | ``TOOLKIT_MAX_BUFFER_BYTES`` |
| USD layers of one stage | 10,000 | ``TOOLKIT_MAX_LAYERS`` |
| Poser morph delta lines (``d``) of one figure | 10,000,000 | ``TOOLKIT_MAX_MORPH_DELTAS`` |
| OBJ file | 1 GiB | (``toolkit.io.obj.MAX_OBJ_BYTES``) |
| FBX file, nodes, samples | 2 GiB, 200,000, 50,000,000 | (``toolkit.io.fbx.MAX_FBX_*``) |
"""
from __future__ import annotations

import os
from pathlib import Path

_DEFAULTS = {"vertices": 20_000_000, "joints": 10_000, "frames": 1_000_000,
             "decompressed_bytes": 256 * 1024 * 1024, "statements": 500_000, "nodes": 1_000_000,
             "buffer_bytes": 2 * 1024 ** 3, "layers": 10_000, "morph_deltas": 10_000_000}


def limit(name: str) -> int:
    """The limit called ``name`` (``vertices``, ``joints``, ``frames``, ``decompressed_bytes``,
    ``statements``, ``nodes``, ``buffer_bytes``, ``layers``, ``morph_deltas``)."""
    value = os.environ.get(f"TOOLKIT_MAX_{name.upper()}")
    if value:
        try:
            return int(value)
        except ValueError:
            pass
    return _DEFAULTS[name]


def check_limit(name: str, value: float, what: str, *, path: str | os.PathLike[str] | None = None,
                where: str | None = None) -> None:
    """Raise a :class:`~toolkit.errors.ReadError` when ``value`` is above the limit ``name``.

    ``what`` says what was counted (``"accessor count"``, ``"frames (duration x rate)"``).
    """
    cap = limit(name)
    if not value <= cap:  # NaN fails too
        from .errors import ReadError

        shown = f"{value:.6g}" if isinstance(value, float) else str(value)
        raise ReadError(f"{what} is {shown}, more than the limit of {cap} (set TOOLKIT_MAX_{name.upper()} "
                        f"to raise it)", path=path, where=where)


def check_frames(start: float, stop: float, fps: float, *, path: str | os.PathLike[str] | Path | None = None,
                 where: str | None = None) -> None:
    """Refuse a resampling from ``start`` to ``stop`` seconds at ``fps`` that makes too many frames."""
    check_limit("frames", (float(stop) - float(start)) * float(fps) + 1, "frames (duration x rate)",
                path=path, where=where)
