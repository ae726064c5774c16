"""Atomic file output: write to a temporary file beside the target, then rename."""
from __future__ import annotations

import atexit
import functools
import os
import shutil
import stat
import sys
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


#: A file at least this large that an output replaces is freed by a helper process (:func:`replace_file`).
DEFERRED_FREE_BYTES = 16 * 2**20
_keepers: list[int] = []


def replace_file(staged: str | os.PathLike[str], target: str | os.PathLike[str]) -> None:
    """``os.replace(staged, target)``; a large file it replaces is freed by a short-lived helper process.

    Renaming over a file drops its last name, and the kernel frees its pages and blocks inside the
    rename: 0.06-0.1 s for a 150 MB point cache on ext4, paid before the command can end. Where
    :func:`os.posix_spawn` and ``cat`` are available, the old file is opened first, so that the rename
    leaves it alive (nameless), and the open file is handed to ``cat`` reading an empty pipe: the
    last close, and the freeing, happen when that process exits, on another core. The replacement
    is the same single atomic rename; a file with other names, or under :data:`DEFERRED_FREE_BYTES`,
    is replaced plainly.
    """
    old = _open_to_free_later(target)
    try:
        os.replace(staged, target)
    except BaseException:
        if old is not None:
            os.close(old)
        raise
    if old is not None:
        _free_in_helper(old)


def _open_to_free_later(target: str | os.PathLike[str]) -> int | None:
    if sys.platform == "win32" or not hasattr(os, "posix_spawn") or _cat() is None:
        return None
    try:
        info = os.lstat(target)
        if not stat.S_ISREG(info.st_mode) or info.st_nlink != 1 or info.st_size < DEFERRED_FREE_BYTES:
            return None
        return os.open(target, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return None


@functools.cache
def _cat() -> str | None:
    return shutil.which("cat")


def _free_in_helper(old: int) -> None:
    """Hand the open file ``old`` to a ``cat`` that exits as soon as this process has closed it."""
    _reap_keepers(block=False)
    read_end = write_end = -1
    try:
        read_end, write_end = os.pipe()
        os.set_inheritable(old, True)
        cat = _cat()
        assert cat is not None  # _open_to_free_later checked it
        pid = os.posix_spawn(cat, ["cat"], os.environ, file_actions=[
            (os.POSIX_SPAWN_DUP2, read_end, 0), (os.POSIX_SPAWN_OPEN, 1, os.devnull, os.O_WRONLY, 0)])
        _keepers.append(pid)
    except OSError:
        pass  # no helper: the close below frees the file here
    finally:
        os.close(old)   # the helper's copy (if any) is now the last reference
        for fd in (read_end, write_end):
            if fd >= 0:
                os.close(fd)   # end of input: cat exits, and its exit frees the old file


def _reap_keepers(*, block: bool) -> None:
    for pid in list(_keepers):
        try:
            done, _ = os.waitpid(pid, 0 if block else os.WNOHANG)
        except ChildProcessError:
            done = pid
        if done:
            _keepers.remove(pid)


def current_umask() -> int:
    """The process's file mode creation mask (``os.umask`` read without changing it)."""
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
            os.chmod(tmp, 0o666 & ~current_umask())
        for tmp, target in reversed(staged):
            replace_file(tmp, target)
        staged.clear()
    except OSError as exc:
        raise WriteError(f"cannot write: {exc.strerror or exc}", path=exc.filename or None) from exc
    finally:
        for tmp, _ in staged:
            try:
                os.unlink(tmp)
            except OSError:
                pass


atexit.register(_reap_keepers, block=True)   # library callers leave no zombie; the CLI ends with os._exit
