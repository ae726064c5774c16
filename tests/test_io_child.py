"""Reading in a forked child while the writers' libraries load (io.read_while_loading, toolkit.io._child)."""
from __future__ import annotations

import logging
import os
import signal
import sys
import threading
import uuid
from pathlib import Path

import numpy as np
import pytest

from conftest import FIXTURES
from toolkit import io, safety
from toolkit.errors import ReadError
from toolkit.io import _child
from toolkit.model import Asset

FIGURE = FIXTURES / "poser" / "Runtime" / "Libraries" / "Character" / "toolkit" / "humanoid.cr2"
WAVE_GLB = FIXTURES / "humanoid-wave.glb"

needs_fork = pytest.mark.skipif(not sys.platform.startswith("linux") or os.environ.get(_child.IN_PROCESS_ENV) == "1",
                                reason="reading in a child needs Linux's fork (and no TOOLKIT_READ_IN_PROCESS=1)")


@pytest.fixture
def one_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    """Earlier tests can leave idle threads behind (dask's offload thread), which rule out forking; the
    tests of the child itself count only this one."""
    monkeypatch.setattr(threading, "active_count", lambda: 1)


def _arrays(value: object) -> list[np.ndarray]:
    found, stack = [], [value]
    while stack:
        item = stack.pop()
        if isinstance(item, np.ndarray):
            found.append(item)
        elif isinstance(item, (list, tuple)):
            stack.extend(item)
        elif isinstance(item, dict):
            stack.extend(item.values())
        elif hasattr(item, "__dataclass_fields__"):
            stack.extend(vars(item).values())
    return found


def _assert_same(a: object, b: object, where: str = "asset") -> None:
    assert type(a) is type(b), where
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True), where
        assert a.flags.writeable == b.flags.writeable, where
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert list(a) == list(b), where
        for key in a:
            _assert_same(a[key], b[key], f"{where}[{key!r}]")
    elif hasattr(a, "__dataclass_fields__"):
        for key in vars(a):
            _assert_same(getattr(a, key), getattr(b, key), f"{where}.{key}")
    else:
        assert a == b, where


@needs_fork
@pytest.mark.parametrize("source", [FIGURE, WAVE_GLB], ids=["poser", "glb"])
def test_the_child_reads_the_same_asset_with_read_only_arrays(source: Path, tmp_path: Path, one_thread) -> None:
    here = io.read(source)
    there = io.read_while_loading(source, [tmp_path / "out.usdc"])
    _assert_same(there, here)   # the arrays' writeable flags included
    assert len(_arrays(there)) > 10
    assert "pxr.UsdSkel" in sys.modules   # loaded beside the read


@pytest.fixture
def test_formats(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """A ``.forktest`` reader (what it does is set per test) and a ``.forkout`` writer whose library is a
    module of its own, not imported yet."""
    library = f"toolkit_fork_test_{uuid.uuid4().hex}"
    (tmp_path / f"{library}.py").write_text("LOADED_IN = __import__('os').getpid()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    behaviour: dict = {}

    def reader(path: Path, **_: object) -> Asset:
        asset = io.read(WAVE_GLB)
        asset.metadata["read_in"] = os.getpid()
        logging.getLogger("toolkit.io.forktest").warning("read %s in %d", path.name, os.getpid())
        safety.note_read(path.with_suffix(".sidecar"))
        action = behaviour.get("action")
        if action == "error":
            raise ReadError("bad statement", path=path, where="line 3")
        if action == "die" and _child.in_child():
            os.kill(os.getpid(), signal.SIGKILL)
        return asset

    for ext, fmt in ((".forktest", io.Format("forktest", (".forktest",), reader, None)),
                     (".forkout", io.Format("forkout", (".forkout",), None, lambda asset, path, **_: None,
                                            writer_libraries=(library,)))):
        monkeypatch.setitem(io._FORMATS, ext, fmt)
    source = tmp_path / "figure.forktest"
    source.write_text("x")
    return source, tmp_path / "out.forkout", library, behaviour


@needs_fork
def test_logs_and_session_of_the_child_are_replayed_here(test_formats, caplog: pytest.LogCaptureFixture,
                                                        one_thread) -> None:
    source, output, library, _ = test_formats
    with caplog.at_level(logging.WARNING, logger="toolkit.io.forktest"), safety.session() as session:
        asset = io.read_while_loading(source, [output])
    child = asset.metadata["read_in"]
    assert child != os.getpid()
    assert sys.modules[library].LOADED_IN == os.getpid()   # the writer's library was imported here
    assert [r.getMessage() for r in caplog.records if r.name == "toolkit.io.forktest"] == \
        [f"read figure.forktest in {child}"]
    assert source.with_suffix(".sidecar").resolve() in session.read
    assert source.resolve() in session.read
    _assert_same(asset.meshes, io.read(WAVE_GLB).meshes)


@needs_fork
def test_an_error_in_the_child_is_raised_here_as_it_was(test_formats, one_thread) -> None:
    source, output, _, behaviour = test_formats
    behaviour["action"] = "error"
    with pytest.raises(ReadError) as caught:
        io.read_while_loading(source, [output])
    assert (caught.value.message, caught.value.path, caught.value.where) == ("bad statement", str(source), "line 3")
    assert str(caught.value) == f"{source}: line 3: bad statement"


@needs_fork
def test_a_child_that_dies_is_read_again_here(test_formats, one_thread) -> None:
    source, output, _, behaviour = test_formats
    behaviour["action"] = "die"
    asset = io.read_while_loading(source, [output])
    assert asset.metadata["read_in"] == os.getpid()


@needs_fork
def test_no_child_without_libraries_to_load_for_large_inputs_or_when_disabled(test_formats, one_thread,
                                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    source, output, _, _ = test_formats
    assert io.read_while_loading(source, [output]).metadata["read_in"] != os.getpid()   # the control case
    # A .glb writer loads nothing slow: read here.
    assert io.read_while_loading(source, [output.with_suffix(".glb")]).metadata["read_in"] == os.getpid()
    limit = io.CHILD_READ_MAX_BYTES
    monkeypatch.setattr(io, "CHILD_READ_MAX_BYTES", 0)   # a large input is read here too
    assert io.read_while_loading(source, [output]).metadata["read_in"] == os.getpid()
    monkeypatch.setattr(io, "CHILD_READ_MAX_BYTES", limit)
    monkeypatch.setenv(_child.IN_PROCESS_ENV, "1")
    assert io.read_while_loading(source, [output]).metadata["read_in"] == os.getpid()


def test_no_child_while_another_thread_runs(test_formats) -> None:
    source, output, library, _ = test_formats
    stop = threading.Event()
    worker = threading.Thread(target=stop.wait)
    worker.start()
    try:
        assert io.read_while_loading(source, [output]).metadata["read_in"] == os.getpid()
    finally:
        stop.set()
        worker.join()


@needs_fork
def test_libraries_named_by_the_caller_load_beside_the_read(test_formats, one_thread) -> None:
    source, _, library, _ = test_formats
    asset = io.read_while_loading(source, libraries=[library])   # no output: what `inspect` does with pyvista
    assert asset.metadata["read_in"] != os.getpid() and sys.modules[library].LOADED_IN == os.getpid()
