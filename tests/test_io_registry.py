import os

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
