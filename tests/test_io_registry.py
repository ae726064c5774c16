import os
import shutil
import sys

import pytest

from toolkit import io
from toolkit.errors import ReadError, UsageError, WriteError
from toolkit.io._atomic import write_files_atomically


def test_registry_knows_every_extension():
    exts = set(io.formats())
    assert {".gltf", ".glb", ".usd", ".usda", ".usdc", ".usdz"} <= exts


def test_unknown_extension_lists_the_choices(tmp_path):
    with pytest.raises(ReadError, match=r"unknown format '.xyz'.*\.glb"):
        io.read(tmp_path / "a.xyz")


def test_write_needs_an_asset(tmp_path):
    with pytest.raises(UsageError, match="expected an Asset"):
        io.write("nope", tmp_path / "a.glb")


def test_atomic_write_leaves_nothing_on_failure(tmp_path, monkeypatch):
    target = tmp_path / "a.bin"
    target.write_bytes(b"old")

    def boom(src, dst):
        raise OSError(28, "No space left on device", str(dst))

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(WriteError, match="No space left on device"):
        write_files_atomically({target: b"new", tmp_path / "b.bin": b"x"})
    monkeypatch.undo()
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin"]


def test_missing_folder_is_a_write_error(tmp_path, figure):
    with pytest.raises(WriteError, match="does not exist"):
        io.write(figure, tmp_path / "no" / "a.glb")


def _deleted_files_open_here(name: str) -> list[str]:
    links = []
    for fd in os.listdir("/proc/self/fd"):
        try:
            links.append(os.readlink(f"/proc/self/fd/{fd}"))
        except OSError:
            pass
    return [link for link in links if name in link and link.endswith("(deleted)")]


@pytest.mark.skipif(not sys.platform.startswith("linux") or shutil.which("cat") is None,
                    reason="the helper process is `cat`, and /proc/self/fd lists open files on Linux")
def test_a_large_replaced_file_is_freed_by_a_helper_and_nothing_is_left(tmp_path, monkeypatch):
    from toolkit.io import _atomic

    monkeypatch.setattr(_atomic, "DEFERRED_FREE_BYTES", 1 << 20)
    target = tmp_path / "cache.npz"
    target.write_bytes(b"o" * (2 << 20))
    old_inode = target.stat().st_ino
    staged = tmp_path / ".cache.npz.tmp"
    staged.write_bytes(b"new")
    _atomic._reap_keepers(block=True)
    _atomic.replace_file(staged, target)
    assert target.read_bytes() == b"new" and sorted(tmp_path.iterdir()) == [target]
    assert len(_atomic._keepers) == 1                                # a helper took the old file
    assert _deleted_files_open_here("cache.npz") == []               # and this process holds none of it
    _atomic._reap_keepers(block=True)
    assert _atomic._keepers == []
    assert target.stat().st_ino != old_inode

    # Small files, and files with another name, are replaced plainly; a failed rename keeps the old file.
    write_files_atomically({target: b"x" * 100})
    assert _atomic._keepers == [] and target.read_bytes() == b"x" * 100
    big = b"b" * (2 << 20)
    target.write_bytes(big)
    os.link(target, tmp_path / "other-name")
    write_files_atomically({target: b"y"})
    assert _atomic._keepers == [] and (tmp_path / "other-name").read_bytes() == big
    (tmp_path / "other-name").unlink()
    target.write_bytes(big)
    with pytest.raises(FileNotFoundError):
        _atomic.replace_file(tmp_path / "missing", target)
    assert target.read_bytes() == big and _atomic._keepers == [] and _deleted_files_open_here("cache.npz") == []
