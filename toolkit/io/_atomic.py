"""Atomic file output: write to a temporary file beside the target, then rename."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import IO, Mapping

from ..errors import WriteError


#: Bytes handed to one ``write``: large writes make the kernel fill fresh large page-cache folios,
#: which cost seconds of system time on a virtual machine whose free memory the host has reclaimed
#: (see docs/performance.md, "Huge pages and large writes").
WRITE_BYTES = 2**20


def write_in_pieces(handle: IO[bytes], data: bytes | memoryview) -> None:
    """``handle.write(data)`` in pieces of :data:`WRITE_BYTES` (see there why)."""
    view = memoryview(data).cast("B")
    for start in range(0, len(view), WRITE_BYTES):
        handle.write(view[start:start + WRITE_BYTES])


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_files_atomically(files: Mapping[str, bytes] | Mapping[Path, bytes] | Mapping[str | os.PathLike[str], bytes]
                           ) -> None:
    """Write several files so that none is left half-written.

    Every file is first written in full to a temporary name in its target
    folder; only then are they renamed into place, the first-listed last
    (list the main file first, its sidecars after it).

    Raises
    ------
    WriteError
        Naming the file that could not be written; temporary files are removed.
    """
    from .. import safety

    safety.check_outputs(files)  # never over a file an input of this command read (a sidecar .bin, a texture)
    staged: list[tuple[str, Path]] = []
    try:
        for target, data in files.items():
            target = Path(target)
            folder = target.parent if str(target.parent) else Path(".")
            if not folder.is_dir():
                raise WriteError(f"folder {str(folder)!r} does not exist", path=target)
            fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
            staged.append((tmp, target))
            with os.fdopen(fd, "wb") as handle:
                write_in_pieces(handle, data)
            os.chmod(tmp, 0o666 & ~_umask())
        for tmp, target in reversed(staged):
            os.replace(tmp, target)
        staged.clear()
    except OSError as exc:
        raise WriteError(f"cannot write: {exc.strerror or exc}", path=exc.filename or None) from exc
    finally:
        for tmp, _ in staged:
            try:
                os.unlink(tmp)
            except OSError:
                pass
