"""Poser morph targets (targetGeom) become blend shapes weighted by their dials (issue 14)."""
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, strategies as st

from conftest import FIXTURES
from toolkit import io
from toolkit.errors import UsageError
from toolkit.ops.lbs import skin_asset

CR2 = FIXTURES / "poser" / "Runtime" / "Libraries" / "Character" / "toolkit" / "humanoid.cr2"


def _morph(name: str, value: float, deltas: list[tuple[int, float, float, float]]) -> str:
    rows = "\n".join(f"\t\t\t\td {i} {x} {y} {z}" for i, x, y, z in deltas)
    return (f"\t\ttargetGeom {name}\n\t\t\t{{\n\t\t\tname {name}\n\t\t\tinitValue {value}\n\t\t\tkeys\n"
            f"\t\t\t\t{{\n\t\t\t\tstatic 0\n\t\t\t\tk 0 {value}\n\t\t\t\t}}\n\t\t\tindexes {len(deltas)}\n"
            f"\t\t\tnumbDeltas 100\n\t\t\tdeltas\n\t\t\t\t{{\n{rows}\n\t\t\t\t}}\n\t\t\t}}\n")


def morphed_figure(tmp_path: Path, morphs: str) -> Path:
    """The bundled figure with morphs added to its head actor's channels, beside the original."""
    text = CR2.read_text()
    head = text.index("actor head:1", text.index("actor head:1") + 1)
    channels = text.index("channels", head)
    opening = text.index("{", channels) + 1
    path = tmp_path / "morphed.cr2"
    path.write_text(text[:opening] + "\n" + morphs + text[opening:])
    return path


def head_vertices(asset) -> np.ndarray:
    """OBJ indices of the head group's vertices, in file order (Poser's numbering of the part)."""
    mesh = asset.meshes[0]
    g = mesh.group_names.index("head")
    return np.unique(mesh.source_vertex[mesh.faces[mesh.face_groups == g]])


def test_morph_deltas_land_on_the_parts_vertices_in_file_order(tmp_path):
    path = morphed_figure(tmp_path, _morph("Nose", 0.5, [(0, 0.0, 0.0, 0.01), (7, 0.0, 0.01, 0.0)])
                          + _morph("Ears", 0.0, [(3, 0.02, 0.0, 0.0)]) + _morph("Empty", 1.0, []))
    geometry = FIXTURES / "poser" / "Runtime" / "Geometries" / "toolkit" / "humanoid.obj"
    asset = io.read(path, geometry=geometry)
    mesh = asset.meshes[0]
    shapes = {s.name: s for s in mesh.blend_shapes}
    assert set(shapes) == {"head.Nose", "head.Ears"}
    assert shapes["head.Nose"].default_weight == 0.5 and shapes["head.Ears"].default_weight == 0.0
    members = head_vertices(asset)
    scale = asset.metadata["scale"]
    nose = shapes["head.Nose"]
    for index, delta in ((0, (0.0, 0.0, 0.01)), (7, (0.0, 0.01, 0.0))):
        ours = np.nonzero(mesh.source_vertex == members[index])[0]
        assert ours.size >= 1 and set(ours) <= set(nose.indices)  # every split copy moves
        rows = np.searchsorted(nose.indices, ours)
        np.testing.assert_allclose(nose.offsets[rows], np.tile(np.array(delta) * scale, (ours.size, 1)))
    assert any("1 morphs have no deltas" in r for r in asset.metadata["report"])
    # the dialled morph moves the figure at rest: the nose vertex sits 0.5 * 0.01 PNU forward
    rest = skin_asset(asset, None)[0][0]
    vertex = np.nonzero(mesh.source_vertex == members[0])[0][0]
    np.testing.assert_allclose(rest[vertex] - skin_asset(io.read(path, geometry=geometry, morphs="none"),
                                                         None)[0][0][vertex], [0, 0, 0.005 * scale], atol=1e-9)


def test_morphs_option_picks_none_some_or_refuses_unknown_names(tmp_path):
    path = morphed_figure(tmp_path, _morph("Nose", 0.5, [(0, 0.0, 0.0, 0.01)]) + _morph("Ears", 0.0, [(3, 0.02, 0, 0)]))
    geometry = FIXTURES / "poser" / "Runtime" / "Geometries" / "toolkit" / "humanoid.obj"
    assert io.read(path, geometry=geometry, morphs="none").meshes[0].blend_shapes == ()
    assert [s.name for s in io.read(path, geometry=geometry, morphs="Ears").meshes[0].blend_shapes] == ["head.Ears"]
    with pytest.raises(UsageError, match="Smile"):
        io.read(path, geometry=geometry, morphs="head.Nose,Smile")


def test_morphs_made_for_other_geometry_are_reported_not_applied(tmp_path):
    path = morphed_figure(tmp_path, _morph("Huge", 1.0, [(999999, 0.0, 0.0, 0.01)]))
    geometry = FIXTURES / "poser" / "Runtime" / "Geometries" / "toolkit" / "humanoid.obj"
    asset = io.read(path, geometry=geometry)
    assert asset.meshes[0].blend_shapes == ()
    assert any("made for other geometry" in r and "head.Huge" in r for r in asset.metadata["report"])


def test_phf_with_two_dialled_morphs_and_a_track_driving_a_third(shared_assets, tmp_path):
    """glTF and USD deform the same (UsdSkel's BakeSkinning against our skinning) and pass the validators."""
    import re

    from gltf_validator import assert_valid
    from usd_reference import baked_points, validation_errors
    from toolkit.io.usd import time_codes
    from toolkit.model.tracks import EulerTracks

    poser = shared_assets / "poser"
    text = (poser / "PHF-LoRes.cr2").read_text(errors="replace")
    for name, value in (("Frown", 0.8), ("SnarlLeft", 0.6)):  # two dials set, as a user saves them
        block = re.search(r"targetGeom PHFEM" + name + r"\b|targetGeom " + name + r"\b", text)
        assert block, name
        k = text.index("k  0  0", block.end())
        text = text[:k] + f"k  0  {value}" + text[k + len("k  0  0"):]
    cr2 = tmp_path / "PHF-dialled.cr2"
    cr2.write_text(text)
    asset = io.read(cr2, geometry=poser / "PHFemaleLowRes.obj")
    shapes = {s.name: s for s in asset.meshes[0].blend_shapes}
    dialled = {n: s.default_weight for n, s in shapes.items() if s.default_weight}
    assert len(dialled) == 2, dialled
    third = "head.EyelidsWidth"
    assert third in shapes
    tracks = EulerTracks(times=np.array([0.0, 0.5, 1.0]), columns=("lForeArm.ry", f"shape:{third}"),
                         values=np.array([[0.0, 0.0], [40.0, 1.0], [80.0, 0.3]]), fps=25)
    from toolkit.ops.bake import bake_motion

    clip, _ = bake_motion(asset.skeleton, tracks)  # a track on PHF goes through the rest-pose retarget
    assert clip.blend_shape_names == (third,)
    from dataclasses import replace

    asset = replace(asset, animations=(clip,))
    glb, usdc = tmp_path / "phf.glb", tmp_path / "phf.usdc"
    io.write(asset, glb)
    io.write(asset, usdc)
    assert_valid(glb)
    assert validation_errors(usdc) == []
    ours = skin_asset(asset, 0)[0]
    theirs = baked_points(usdc, [float(c) for c in time_codes(clip.times, clip.fps)])
    body = theirs["body"]
    assert np.abs(body - ours).max() < 1e-5
    back = io.read(glb)
    np.testing.assert_allclose(skin_asset(back, 0)[0], ours, atol=1e-5)
    moved = np.abs(ours[12] - skin_asset(replace(asset, meshes=(replace(asset.meshes[0], blend_shapes=()),)
                                                 + asset.meshes[1:]), 0)[0][12]).max()
    assert moved > 1e-4  # the morphs move the face


def test_pose_saved_applies_the_cr2s_own_keys(tmp_path):
    """--pose saved: the figure as its CR2 was saved (keys at frame 0), not the geometry's rest."""
    import re

    from toolkit.cli import main
    from toolkit.ops.fk import forward_kinematics

    text = CR2.read_text()
    fore = text.index("actor lForeArm:1", text.index("actor lForeArm:1") + 1)
    rotate = text.index("rotateY", fore)
    k = re.compile(r"k\s+0\s+0\b").search(text, rotate)
    saved = tmp_path / "posed.cr2"
    saved.write_text(text[:k.start()] + "k  0  60" + text[k.end():])
    geometry = FIXTURES / "poser" / "Runtime" / "Geometries" / "toolkit" / "humanoid.obj"
    out = tmp_path / "posed.glb"
    assert main(["convert", str(saved), "--geometry", str(geometry), "--pose", "saved", "-o", str(out),
                 "--json"]) == 0
    asset = io.read(out)
    assert len(asset.animations) == 1 and asset.animations[0].frame_count == 1
    world = forward_kinematics(asset.skeleton, asset.animations[0])[0]
    rest = forward_kinematics(asset.skeleton)[0]
    hand = asset.skeleton.index("lHand")
    assert np.linalg.norm(world[hand, :3, 3] - rest[hand, :3, 3]) > 0.1  # the forearm turned 60 degrees
    assert main(["convert", str(saved), "--geometry", str(geometry), "--pose", "saved", "--motion",
                 str(FIXTURES / "motions" / "wave.csv"), "-o", str(tmp_path / "x.glb")]) == 2


@given(st.lists(st.sampled_from(["actor", "prop", "hairProp", "figure", "targetGeom", " ", "\t", "\n", "\r\n", "\r",
                                 "x", "_", "\u00e9", "1", "{", "propx", "actor:1", "\x0c", "\xa0"]), max_size=30))
def test_morph_heads_found_by_string_search_as_by_the_regex(parts):
    from toolkit.io import poser

    text = "".join(parts)
    assert poser._morph_heads(text) == [(m.start(), m.end(), m.group(1), m.group(2))
                                        for m in poser._MORPH_HEADS.finditer(text)]


def test_a_face_pose_file_sets_the_figures_morph_dials(tmp_path, capsys):
    """A face pose (.fc2) is a pose file of morph dials: ``targetGeom NAME { keys { k 0 VALUE } }`` under an actor;
    each becomes the weight of the figure's blend shape actor.NAME (with any joint rotations beside it)."""
    from toolkit.cli import main

    path = morphed_figure(tmp_path, _morph("Nose", 0.0, [(0, 0.0, 0.0, 0.01)]) + _morph("Ears", 0.0, [(3, 0.02, 0, 0)]))
    geometry = FIXTURES / "poser" / "Runtime" / "Geometries" / "toolkit" / "humanoid.obj"
    pose = tmp_path / "smile.fc2"
    dial = "\t\ttargetGeom {0}\n\t\t\t{{\n\t\t\tkeys\n\t\t\t\t{{\n\t\t\t\tstatic 0\n\t\t\t\tk 0 {1}\n\t\t\t\t}}\n\t\t\t}}\n"
    pose.write_text("{\nversion\n\t{\n\tnumber 4.01\n\t}\nactor head:1\n\t{\n\tchannels\n\t\t{\n" + dial.format("Nose", 0.8)
                    + dial.format("Ears", 0.3) + dial.format("Frown", 1) + "\t\trotateY yrot\n\t\t\t{\n\t\t\tkeys\n"
                    "\t\t\t\t{\n\t\t\t\tk 0 10\n\t\t\t\t}\n\t\t\t}\n\t\t}\n\t}\n}\n")
    out = tmp_path / "smile.glb"
    assert main(["convert", str(path), "--geometry", str(geometry), "--motion", str(pose), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "pose: 1 actors applied" in printed and "pose: 2 morph dials applied; the figure lacks head.Frown" in printed
    clip = io.read(out).animations[0]
    weights = dict(zip(clip.blend_shape_names, clip.blend_shape_weights[0]))
    assert weights == pytest.approx({"head.Nose": 0.8, "head.Ears": 0.3})
