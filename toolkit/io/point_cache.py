"""Point caches as ``.npz``: written a chunk of frames at a time, so memory never holds the whole cache.

The file is what ``numpy.savez`` writes for ``{"times": (F,) seconds, <mesh name>: (F, V, 3) float32, ...}``
(an uncompressed zip of ``.npy`` members), and ``numpy.load`` reads it; only the writing is streamed.
"""
from __future__ import annotations

import os
import tempfile
import zipfile
from pathlib import Path
from typing import Iterable

import numpy as np

from ..errors import WriteError
from ._atomic import current_umask, replace_file, write_in_pieces


def write_npz_chunks(path: str | os.PathLike[str], times: np.ndarray,
                     meshes: list[tuple[str, int, Iterable[np.ndarray]]]) -> None:
    """Write an ``.npz`` point cache atomically from chunks of frames.

    Parameters
    ----------
    path : path
    times : array_like, shape (F,)
        Seconds of each frame (stored as ``times``).
    meshes : list of (name, vertex count, iterable of arrays of shape (F_chunk, V, 3))
        Per mesh, consecutive chunks covering all F frames, stored as float32
        under the mesh's name (a repeated name keeps the last mesh, as a dict would).
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise WriteError(f"folder {str(folder)!r} does not exist", path=path)
    times = np.asarray(times)
    frames = times.shape[0]
    last = {name: k for k, (name, _, _) in enumerate(meshes)}
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as handle, zipfile.ZipFile(handle, mode="w", compression=zipfile.ZIP_STORED,
                                                            allowZip64=True) as archive:
            with archive.open("times.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, times, allow_pickle=False)
            for k, (name, vertices, chunks) in enumerate(meshes):
                if last[name] != k:
                    continue
                with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array_header_1_0(member, {"descr": np.dtype("<f4").str,
                                                                  "fortran_order": False,
                                                                  "shape": (frames, vertices, 3)})
                    written = 0
                    for chunk in chunks:
                        chunk = np.ascontiguousarray(chunk, dtype="<f4")
                        if chunk.shape[1:] != (vertices, 3) or written + chunk.shape[0] > frames:
                            raise WriteError(f"mesh {name!r}: a chunk of shape {chunk.shape} does not fit "
                                             f"({frames}, {vertices}, 3)", path=path)
                        # 1 MiB writes: one write of a whole 64 MiB chunk cost 0.5-3 s of system time here.
                        write_in_pieces(member, memoryview(chunk.reshape(-1)))  # type: ignore[arg-type]  # arrays are buffers
                        written += chunk.shape[0]
                    if written != frames:
                        raise WriteError(f"mesh {name!r}: {written} frames of points for {frames} times", path=path)
        os.chmod(tmp, 0o666 & ~current_umask())
        replace_file(tmp, path)
    except OSError as exc:
        raise WriteError(f"cannot write: {exc.strerror or exc}", path=path) from exc
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
