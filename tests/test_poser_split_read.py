"""A large Poser figure read on two cores: the OBJ and most morph deltas in a forked child (toolkit.io.poser).

The split must not change anything a caller can see: the asset, which error is raised for a bad file,
the log and safety records.
"""
from __future__ import annotations

import logging
import os
import shutil
import signal
from pathlib import Path

import pytest

from conftest import FIXTURES
from test_io_child import _assert_same, needs_fork
from toolkit import io, safety
from toolkit.errors import ReadError
from toolkit.io import _child, poser

RUNTIME = FIXTURES / "poser" / "Runtime"
FIGURE_IN_RUNTIME = Path("Libraries") / "Character" / "toolkit" / "humanoid.cr2"


@pytest.fixture
def split(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Every figure is split (the bundled one is small), half of the deltas each side; the pids of the children."""
    monkeypatch.setattr(poser, "SPLIT_READ_MIN_CHARACTERS", 0)
    monkeypatch.setattr(poser, "SPLIT_DELTAS_HERE", 0.5)
    monkeypatch.setattr("threading.active_count", lambda: 1)   # idle threads of earlier tests rule out forking
    children: list[int] = []
    start = _child.start

    def counted(*args, **kwargs):
        running = start(*args, **kwargs)
        children.append(running._pid)
        return running

    monkeypatch.setattr(_child, "start", counted)
    return children


def _morph(name: str, deltas: list[str]) -> str:
    rows = "\n".join(f"\t\t\t\t{row}" for row in deltas)
    return (f"\t\ttargetGeom {name}\n\t\t\t{{\n\t\t\tname {name}\n\t\t\tinitValue 0.5\n\t\t\tkeys\n"
            f"\t\t\t\t{{\n\t\t\t\tstatic 0\n\t\t\t\tk 0 0.5\n\t\t\t\t}}\n\t\t\tindexes {len(deltas)}\n"
            f"\t\t\tnumbDeltas 100\n\t\t\tdeltas\n\t\t\t\t{{\n{rows}\n\t\t\t\t}}\n\t\t\t}}\n")


def _figure(tmp_path: Path, morphs: dict[str, list[tuple[str, list[str]]]], *, text_edit=None) -> Path:
    """The bundled figure in a Runtime of its own, with ``morphs`` in the channels of the named actors."""
    root = tmp_path / "Runtime"
    shutil.copytree(RUNTIME, root, dirs_exist_ok=True)
    path = root / FIGURE_IN_RUNTIME
    text = (RUNTIME / FIGURE_IN_RUNTIME).read_text()
    for actor, targets in morphs.items():
        at = text.index(f"actor {actor}", text.index(f"actor {actor}") + 1)   # the second block: the channels
        opening = text.index("{", text.index("channels", at)) + 1
        text = text[:opening] + "\n" + "".join(_morph(name, rows) for name, rows in targets) + text[opening:]
    if text_edit is not None:
        text = text_edit(text)
    path.write_text(text)
    return path


def _deltas(*rows: tuple[int, float, float, float]) -> list[str]:
    return [f"d {i} {x} {y} {z}" for i, x, y, z in rows]


MORPHS = {"head:1": [("Nose", _deltas((0, 0, 0, 0.01), (7, 0, 0.01, 0))), ("Ears", _deltas((3, 0.02, 0, 0))),
                     ("Cheeks", _deltas(*[(i, 0, 0, 0.001 * i) for i in range(20)])),
                     ("Nose", _deltas((1, 0, 0, 0.03)))],   # a second Nose: the last one wins, in the first place
          "lHand:1": [("Fist", _deltas(*[(i, 0.001 * i, 0, 0) for i in range(12)]))],
          "rHand:1": [("Fist", _deltas(*[(i, 0, 0.001 * i, 0) for i in range(12)]))]}


def _read_in_process(path: Path, monkeypatch: pytest.MonkeyPatch, **options):
    with monkeypatch.context() as m:
        m.setenv(_child.IN_PROCESS_ENV, "1")
        return io.read(path, **options)


def _error(path: Path, **options) -> str:
    with pytest.raises(ReadError) as caught:
        io.read(path, **options)
    return str(caught.value)


@needs_fork
def test_the_split_read_gives_the_asset_of_the_read_in_order(tmp_path, split, monkeypatch) -> None:
    path = _figure(tmp_path, MORPHS)
    geometry, read_here = poser._geometry, []
    monkeypatch.setattr(poser, "_geometry", lambda *a, **k: read_here.append(os.getpid()) or geometry(*a, **k))
    with safety.session() as session:
        asset = io.read(path)
    assert len(split) == 1 and read_here == []   # the OBJ was read in the child only
    with safety.session() as in_order:
        reference = _read_in_process(path, monkeypatch)
    _assert_same(asset, reference)
    assert session.read == in_order.read
    names = [shape.name for shape in asset.meshes[0].blend_shapes]
    assert names == ["head.Nose", "head.Ears", "head.Cheeks", "lHand.Fist", "rHand.Fist"]
    # Each side converted some deltas, and the repeated Nose is on the child's side.
    blocks = poser._delta_blocks(path.read_text())
    assert [morph for _, morph, _, _ in blocks[poser._split_point(blocks):]] == ["Nose", "Fist", "Fist"]
    _assert_same(io.read(path, morphs="none"), _read_in_process(path, monkeypatch, morphs="none"))


@needs_fork
def test_a_wrong_guess_of_the_obj_is_dropped_with_everything_its_child_did(tmp_path, split, monkeypatch,
                                                                         caplog) -> None:
    """A ``figureResFile`` inside a block comes first in the text; the figure's own one names the real OBJ."""
    decoy = tmp_path / "Runtime" / "Geometries" / "toolkit" / "decoy.obj"
    (decoy.parent / "decoy.mtl").parent.mkdir(parents=True, exist_ok=True)
    (decoy.parent / "decoy.mtl").write_text("newmtl skin\nKd 1 0 0\n")

    def nested_decoy(text: str) -> str:
        return text.replace("\tnumber 4.01\n", "\tnumber 4.01\n\tfigureResFile :Runtime:Geometries:toolkit:decoy.obj\n", 1)

    path = _figure(tmp_path, MORPHS, text_edit=nested_decoy)
    # The decoy names a material library (read, and recorded) and one that is missing (logged).
    decoy.write_text("mtllib decoy.mtl\nmtllib missing.mtl\n" + (RUNTIME / "Geometries" / "toolkit" /
                                                                 "humanoid.obj").read_text())
    assert poser._RES_FILE_LINE.search(path.read_text()).group(1).endswith("decoy.obj")
    with safety.session() as session, caplog.at_level(logging.INFO, logger="toolkit"):
        asset = io.read(path)
    assert len(split) == 1
    _assert_same(asset, _read_in_process(path, monkeypatch))
    assert not any(p.name.startswith("decoy") for p in session.read), session.read
    assert "missing.mtl" not in caplog.text
    with pytest.raises(ChildProcessError):
        os.waitpid(split[0], os.WNOHANG)   # the cancelled child was reaped


@needs_fork
@pytest.mark.parametrize("case", ["missing obj", "bad delta here", "bad delta in the child", "obj and delta",
                                  "limit crossed in the child"])
def test_a_bad_file_gets_the_error_reading_in_order_gives(tmp_path, split, monkeypatch, case: str) -> None:
    morphs = {actor: list(targets) for actor, targets in MORPHS.items()}
    edit = None
    if case in ("missing obj", "obj and delta"):
        def edit(text: str) -> str:
            return text.replace("toolkit:humanoid.obj", "toolkit:nowhere.obj")
    if case in ("bad delta here", "obj and delta"):
        morphs["head:1"] = [("Nose", ["d 0 0 x 0.01"])] + morphs["head:1"][1:]
    if case == "bad delta in the child":
        morphs["rHand:1"] = [("Fist", _deltas((0, 0, 0, 1)) + ["d 1 0 0"])]
    path = _figure(tmp_path, morphs, text_edit=edit)
    if case == "limit crossed in the child":
        text = path.read_text()
        blocks = poser._delta_blocks(text)
        here = sum(text.count("\n", opened, closed) for _, _, opened, closed in blocks[:poser._split_point(blocks)])
        there = sum(text.count("\n", opened, closed) for _, _, opened, closed in blocks[poser._split_point(blocks):])
        # Crossed by the child's last block, where the child's own lines alone stay within the limit.
        monkeypatch.setenv("TOOLKIT_MAX_MORPH_DELTAS", str(here + there - 1))
    message = _error(path)
    assert len(split) == 1
    monkeypatch.setenv(_child.IN_PROCESS_ENV, "1")
    assert message == _error(path)
    expected = {"missing obj": "nowhere.obj", "bad delta here": "targetGeom 'Nose'",
                "bad delta in the child": "actor 'rHand' targetGeom 'Fist'", "obj and delta": "nowhere.obj",
                "limit crossed in the child": "actor 'rHand' targetGeom 'Fist': morph delta lines"}[case]
    assert expected in message


@needs_fork
def test_a_child_that_dies_means_the_obj_and_deltas_are_read_here(tmp_path, split, monkeypatch, caplog) -> None:
    geometry = poser._geometry

    def dies_in_the_child(*args, **kwargs):
        if _child.in_child():
            logging.getLogger("toolkit.io.poser").warning("about to die")
            os.kill(os.getpid(), signal.SIGKILL)
        return geometry(*args, **kwargs)

    monkeypatch.setattr(poser, "_geometry", dies_in_the_child)
    path = _figure(tmp_path, MORPHS)
    with caplog.at_level(logging.WARNING, logger="toolkit.io.poser"):
        asset = io.read(path)
    assert len(split) == 1
    assert "about to die" not in caplog.text
    monkeypatch.setattr(poser, "_geometry", geometry)
    _assert_same(asset, _read_in_process(path, monkeypatch))


def test_small_figures_and_no_fork_are_read_in_order(tmp_path, monkeypatch) -> None:
    started: list[object] = []
    monkeypatch.setattr(_child, "start", lambda *args, **kwargs: started.append(args))
    path = _figure(tmp_path, MORPHS)
    io.read(path)   # the bundled figure is far below SPLIT_READ_MIN_CHARACTERS
    monkeypatch.setattr(poser, "SPLIT_READ_MIN_CHARACTERS", 0)
    monkeypatch.setenv(_child.IN_PROCESS_ENV, "1")
    io.read(path)
    assert started == []


@needs_fork
def test_phf_is_split_by_default_and_reads_the_same(shared_assets, monkeypatch) -> None:
    phf = shared_assets / "poser" / "PHF-LoRes.cr2"
    monkeypatch.setattr("threading.active_count", lambda: 1)
    started: list[int] = []
    start = _child.start
    monkeypatch.setattr(_child, "start", lambda *a, **k: started.append(1) or start(*a, **k))
    asset = io.read(phf)   # 4 MB, 61 morphs
    assert started == [1] and len(asset.meshes[0].blend_shapes) > 50
    _assert_same(asset, _read_in_process(phf, monkeypatch))
