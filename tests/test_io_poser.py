import gzip
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import FIXTURES
from toolkit import io, safety
from toolkit.cli import main
from toolkit.errors import ReadError
from toolkit.safety import OutsideRootError
from toolkit.io.obj import parse_obj
from toolkit.io.poser import parse_figure, resolve_geometry, sphere_zone
from toolkit.io.poser_grammar import parse
from toolkit.model import Asset
from toolkit.ops.fk import animation_from_euler
from toolkit.ops.lbs import skin_asset
from toolkit.ops.validate import validate_asset

FIGURE = FIXTURES / "poser" / "Runtime" / "Libraries" / "Character" / "toolkit" / "humanoid.cr2"
LEFT_ARM_BELOW_ELBOW = {"lForeArm", "lHand"} | {f"l{f}{k}" for f in ("Thumb", "Index", "Mid", "Ring", "Pinky")
                                               for k in (1, 2, 3)}


def moved_groups_when_bending(asset: Asset, joint: str, degrees: float = 90.0) -> dict[str, int]:
    skel, mesh = asset.skeleton, asset.meshes[0]
    angles = np.zeros((1, skel.joint_count, 3))
    angles[0, skel.index(joint), 1] = np.radians(degrees)
    clip = animation_from_euler(skel, np.zeros(1), angles, fps=25)
    posed = skin_asset(Asset(skeleton=skel, meshes=asset.meshes, skins=asset.skins, animations=(clip,)))[0][0]
    moved = np.linalg.norm(posed - mesh.points, axis=1) > 1e-7
    # A vertex counts for every group it belongs to.
    vertex = mesh.faces.reshape(-1)
    group = np.repeat(mesh.face_groups, 3)
    hits = {}
    for g, name in enumerate(mesh.group_names):
        vs = np.unique(vertex[group == g])
        if moved[vs].any():
            hits[name] = int(moved[vs].sum())
    return hits


def test_parser_handles_crlf_continuations_and_unknown_blocks():
    tree = parse("{\r\nversion\r\n\t{\r\n\tnumber 4.01\r\n\t}\r\nmystery { deep { x 1 } }\r\n"
                 "figure\r\n\t{\r\n\taddChild a:1\r\n\t\tb:1\r\n\t}\r\n}\r\n")
    assert tree.first("version").first("number").args == ["4.01"]
    assert tree.first("figure").first("addChild").args == ["a:1", "b:1"]
    assert tree.first("mystery").children[0].key == "deep"


def _tree(text: str, ignore: frozenset) -> tuple:
    def dump(n):
        return n.key, tuple(n.args), n.line, None if n.children is None else tuple(dump(c) for c in n.children)
    try:
        return dump(parse(text, "x.cr2", ignore=ignore))
    except ReadError as exc:
        return ("error", str(exc))


_LINE_PARTS = ["{", "}", "actor a:1", "d 1 2 3 4", "\td\t5 0.1 0.2 0.3", "d", "d{", "k 0 1", "-1.5e2 3", ".5", "a:2",
               ":x", "name Hip", "  ", "\x0c", "x {", "} y", "{ z 1 }", "hidden 1 }"]


@settings(max_examples=300, deadline=None)
@given(lines=st.lists(st.lists(st.sampled_from(_LINE_PARTS), max_size=3).map(" ".join), max_size=30),
       ignore=st.sampled_from([frozenset(), frozenset({"d"})]))
def test_parser_reads_lf_crlf_and_cr_files_alike(lines, ignore):
    # LF and CRLF text is split in one go, lone-CR text line by line: same statements, lines and errors.
    text = "\n".join(lines) + "\n"
    expected = _tree(text, ignore)
    assert _tree(text.replace("\n", "\r\n"), ignore) == expected
    assert _tree(text.replace("\n", "\r"), ignore) == expected
    # LF text split a slab of lines at a time (big files): the same, whatever the slab's size
    import toolkit.io.poser_grammar as grammar

    saved = grammar.SLAB_CHARACTERS
    try:
        for size in (1, 7, 40):
            grammar.SLAB_CHARACTERS = size
            assert _tree(text, ignore) == expected
            assert _tree(text.replace("\n", "\r\n"), ignore) == expected
    finally:
        grammar.SLAB_CHARACTERS = saved


@pytest.mark.parametrize("text, message", [
    ("{\n actor a:1\n {\n name a\n }\n}\n}\n", r"line 7: unbalanced '}'"),
    ("{\n actor a:1\n {\n name a\n", r"line 2: the file ends inside the block 'actor a:1' opened at line 2"),
])
def test_unbalanced_and_truncated_files(text, message):
    with pytest.raises(ReadError, match=message):
        parse(text, "x.cr2")


def test_fixture_figure_imports_onto_all_56_canonical_joints():
    asset = io.read(FIGURE)
    skel, mesh, skin = asset.skeleton, asset.meshes[0], asset.skins[0]
    assert skel.joint_count == 56 and skel.names[0] == "BODY"
    assert len(mesh.group_names) == 55 and not asset.metadata["report"]
    obj = parse_obj(FIGURE.parents[3] / "Geometries" / "toolkit" / "humanoid.obj")
    assert np.max(np.abs(mesh.points - obj.positions[mesh.source_vertex] * 2.62128)) < 1e-6
    assert np.max(np.abs(skin.weights.sum(axis=1) - 1)) < 1e-6 and skin.influences <= 4
    assert validate_asset(asset, max_influences=4).ok
    # Poser's per-part rotation orders came through (hip: rotateY, rotateZ, rotateX -> R = Rx Rz Ry).
    orders = dict(zip(skel.names, skel.metadata["rotation_orders"]))
    assert orders["hip"] == "XZY" and orders["lForeArm"] == "YZX" and orders["lShldr"] == "ZYX"


def test_fixture_bend_moves_only_the_left_arm_below_the_elbow():
    hits = moved_groups_when_bending(io.read(FIGURE), "lForeArm")
    assert set(hits) - {"lShldr"} == LEFT_ARM_BELOW_ELBOW
    assert "lShldr" in hits  # the elbow blend zone of the upper arm


def test_phf_imports(shared_assets):
    import time

    cr2 = shared_assets / "poser" / "PHF-LoRes.cr2"
    start = time.perf_counter()
    asset = io.read(cr2)
    seconds = time.perf_counter() - start
    assert seconds < 5.0
    skel, mesh, skin = asset.skeleton, asset.meshes[0], asset.skins[0]
    assert len(mesh.group_names) == 53
    assert skel.joint_count == 60 and skel.names[:56] == tuple(io.read(FIGURE).skeleton.names)
    assert set(skel.names[56:]) == {"lBreast1", "lBreast2", "rBreast1", "rBreast2"}
    report = " ".join(asset.metadata["report"])
    assert "synthesized 2 canonical joints the figure lacks: lButtock, rButtock" in report
    assert dict(zip(skel.names, skel.source_names))["leftEye"] == "lEye"
    obj = parse_obj(shared_assets / "poser" / "PHFemaleLowRes.obj")
    assert mesh.vertex_count >= 15981
    assert np.max(np.abs(mesh.points - obj.positions[mesh.source_vertex] * 2.62128)) < 1e-6
    assert np.max(np.abs(skin.weights.sum(axis=1) - 1)) < 1e-6
    # Synthesized buttocks sit at their thighs' origins with zero length.
    pos = dict(zip(skel.names, skel.rest_positions()))
    assert np.allclose(pos["lButtock"], pos["lThigh"])


def test_phf_bend_moves_only_the_left_arm_below_the_elbow(shared_assets):
    hits = moved_groups_when_bending(io.read(shared_assets / "poser" / "PHF-LoRes.cr2"), "lForeArm")
    assert set(hits) - {"lShldr"} == LEFT_ARM_BELOW_ELBOW
    assert 0 < hits.get("lShldr", 0) < 204  # part of the upper arm: its elbow blend zone


def test_mapping_cubes_is_a_generic_two_bone_rig(shared_assets):
    asset = io.read(shared_assets / "poser" / "MappingCubes.cr2")
    assert asset.skeleton.names == ("c0", "c1") and asset.skeleton.parents.tolist() == [-1, 0]
    assert any("generic rig" in line for line in asset.metadata["report"])
    with pytest.raises(ReadError, match="not a human figure"):
        io.read(shared_assets / "poser" / "MappingCubes.cr2", require_canonical=True)


def test_crz_is_gzip_and_bombs_are_refused(tmp_path, monkeypatch):
    crz = tmp_path / "Runtime" / "Libraries" / "humanoid.crz"
    crz.parent.mkdir(parents=True)
    crz.write_bytes(gzip.compress(FIGURE.read_bytes()))
    asset = io.read(crz, geometry=FIGURE.parents[3] / "Geometries" / "toolkit" / "humanoid.obj")
    assert asset.skeleton.joint_count == 56
    bomb = tmp_path / "bomb.crz"
    bomb.write_bytes(gzip.compress(b"{" + b" " * (64 * 1024 * 1024) + b"}"))
    monkeypatch.setenv("TOOLKIT_MAX_DECOMPRESSED_BYTES", str(8 * 1024 * 1024))
    with pytest.raises(ReadError, match="bomb.crz: decompresses to more than 8388608 bytes"):
        io.read(bomb)


def test_geometry_resolution_lists_every_path_tried(tmp_path):
    cr2 = tmp_path / "a" / "fig.cr2"
    cr2.parent.mkdir()
    with pytest.raises(ReadError, match=r"geometry ':Runtime:Geometries:x:y.obj' not found; tried: .*y.obj"):
        resolve_geometry(cr2, ":Runtime:Geometries:x:y.obj")
    runtime_obj = tmp_path / "Runtime" / "Geometries" / "x" / "y.obj"
    runtime_obj.parent.mkdir(parents=True)
    runtime_obj.write_text("v 0 0 0\n")
    # A CR2 outside any Runtime folder may only read its own folder, unless the Runtime is allowed.
    with pytest.raises(OutsideRootError, match="figureResFile :Runtime:Geometries:x:y.obj.*outside"):
        resolve_geometry(cr2, ":Runtime:Geometries:x:y.obj")
    with safety.session([tmp_path / "Runtime"]):
        assert resolve_geometry(cr2, ":Runtime:Geometries:x:y.obj") == runtime_obj
    inside = tmp_path / "Runtime" / "Libraries" / "fig.cr2"
    inside.parent.mkdir()
    assert resolve_geometry(inside, ":Runtime:Geometries:x:y.obj") == runtime_obj


def _broken(tmp_path: Path, old: str, new: str, count: int = 1) -> Path:
    text = FIGURE.read_bytes().decode("latin-1")
    assert old in text
    path = tmp_path / "Runtime" / "Libraries" / "broken.cr2"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(text.replace(old, new, count).encode("latin-1"))
    return path


@pytest.mark.parametrize("old, new, message", [
    ("parent lForeArm:1", "parent nowhere:1", r"actor 'lHand'.*parent 'nowhere' is not an actor"),
    ("origin 0.175487", "origin abc", r"line \d+: actor 'lForeArm' origin needs 3 numbers"),
    ("addChild hip:1\r\n\t\tBODY:1", "addChild hip:1\r\n\t\tlToe:1", r"cycle: .*hip"),
])
def test_bad_figures_name_the_actor_or_line(tmp_path, old, new, message):
    path = _broken(tmp_path, old, new)
    with pytest.raises(ReadError, match=message):
        io.read(path, geometry=FIGURE.parents[3] / "Geometries" / "toolkit" / "humanoid.obj")


def test_bad_figure_through_the_cli_exits_2_and_writes_nothing(tmp_path, capsys):
    truncated = tmp_path / "cut.cr2"
    truncated.write_bytes(FIGURE.read_bytes()[:50_000])
    out = tmp_path / "out.glb"
    assert main(["convert", str(truncated), "-o", str(out)]) == 2
    assert "cut.cr2: line" in capsys.readouterr().err and not out.exists()
    missing = _broken(tmp_path, "humanoid.obj", "nothere.obj", count=2)
    assert main(["convert", str(missing), "-o", str(out)]) == 2
    assert "tried:" in capsys.readouterr().err and not out.exists()


def test_sphere_zone_falloff():
    inner = np.eye(4)
    outer = np.diag([2.0, 2.0, 2.0, 1.0])
    z = sphere_zone(np.array([[0, 0, 0], [0.9, 0, 0], [1.5, 0, 0], [2.5, 0, 0]], float), inner, outer)
    assert z[0] == 1 and z[1] == 1 and 0 < z[2] < 1 and z[3] == 0


def test_fixture_figure_converts_to_valid_gltf_and_usd(tmp_path):
    from gltf_validator import assert_valid
    from usd_reference import validation_errors

    asset = io.read(FIGURE)
    io.write(asset, tmp_path / "h.glb")
    io.write(asset, tmp_path / "h.usda")
    assert_valid(tmp_path / "h.glb")
    assert validation_errors(tmp_path / "h.usda") == []


def test_plain_grouped_obj_is_auto_rigged():
    asset = io.read(FIGURE.parents[3] / "Geometries" / "toolkit" / "humanoid.obj")
    assert asset.skeleton is not None and asset.skeleton.joint_count == 56
    assert np.allclose(asset.skins[0].weights.sum(axis=1), 1.0)
    pos = dict(zip(asset.skeleton.names, asset.skeleton.rest_positions()))
    assert pos["lHand"][0] > pos["lForeArm"][0] > pos["lShldr"][0] > 0   # left arm along +X
    assert pos["head"][1] > pos["neck"][1] > pos["chest"][1] > pos["hip"][1]
    assert any("lForeArm" in line for line in asset.metadata["report"])


def test_figure_parse_reads_channels(shared_assets):
    fig = parse_figure(shared_assets / "poser" / "PHF-LoRes.cr2")
    lshldr = fig.actors["lShldr"]
    assert lshldr.parent == "lCollar" and lshldr.rotation_order == "ZYX"  # rotateX, rotateY, rotateZ
    assert fig.actors["lForeArm"].rotation_order == "YZX"                 # rotateX, rotateZ, rotateY
    assert fig.actors["hip"].rotation_order == "XZY"                      # rotateY, rotateZ, rotateX
    assert lshldr.inner is not None and lshldr.limits["rotateX"] == (-60.0, 60.0)
    assert fig.geometry == ":Runtime:Geometries:ProjectHuman:PHFemaleLowRes.obj"


def test_phf_converts_to_valid_gltf_and_usd(shared_assets, tmp_path):
    from gltf_validator import assert_valid
    from usd_reference import validation_errors

    asset = io.read(shared_assets / "poser" / "PHF-LoRes.cr2", max_influences=8)
    io.write(asset, tmp_path / "phf.glb", max_influences=8)
    io.write(asset, tmp_path / "phf.usdc")
    assert_valid(tmp_path / "phf.glb")
    assert validation_errors(tmp_path / "phf.usdc") == []
    back = io.read(tmp_path / "phf.glb")
    assert back.skeleton.names == asset.skeleton.names
    assert back.skeleton.source_names[asset.skeleton.index("leftEye")] == "lEye"


WEIGHT_MAP_CR2 = """{
version
	{
	number 11
	}
figureResFile :Runtime:Geometries:cubes.obj
actor BODY:1
	{
	}
actor c0:1
	{
	storageOffset 0 0 0
	geomHandlerGeom 13 c0
	}
actor c1:1
	{
	storageOffset 0 0 0
	geomHandlerGeom 13 c1
	}
actor BODY:1
	{
	name BODY
	parent UNIVERSE
	origin 0 0 0
	}
actor c0:1
	{
	name c0
	parent BODY:1
	weightMap c1_map
		{
		numbVerts 2
		v 1 0.75
		v 3 0.25
		}
	channels
		{
		rotateX xrot
			{
			}
		}
	endPoint 1 0 0
	origin 0 0 0
	orientation 0 0 0
	}
actor c1:1
	{
	name c1
	parent c0:1
	channels
		{
		jointZ jointz
			{
			otherActor c0:1
			zones
				{
				weightmapzone
					{
					active 1
					mapname c1_map
					}
				}
			}
		rotateX xrot
			{
			}
		}
	endPoint 2 0 0
	origin 1 0 0
	orientation 0 0 0
	}
figure
	{
	root BODY:1
	addChild c0:1
		BODY:1
	addChild c1:1
		c0:1
	}
}
"""


def test_weight_maps_named_by_joint_zones_weight_the_parent_part(tmp_path):
    obj = tmp_path / "cubes.obj"
    obj.write_text("v 0 0 0\nv 0.9 0 0\nv 0 0.1 0\nv 0.9 0.1 0\nv 1.1 0 0\nv 2 0 0\nv 1.1 0.1 0\n"
                   "g c0\nf 1 2 4 3\ng c1\nf 5 6 7\n")
    cr2 = tmp_path / "cubes.cr2"
    cr2.write_text(WEIGHT_MAP_CR2)
    asset = io.read(cr2, scale=1.0)
    skel, mesh, skin = asset.skeleton, asset.meshes[0], asset.skins[0]
    dense = skin.dense(skel.joint_count)
    c0, c1 = skel.index("c0"), skel.index("c1")
    by_source = {int(s): dense[v] for v, s in enumerate(mesh.source_vertex)}
    # c0's vertices (OBJ 0-3, group-local 0-3): the map gives c1 0.75 on local vertex 1 and 0.25 on 3.
    assert np.isclose(by_source[1][c1], 0.75) and np.isclose(by_source[3][c1], 0.25)
    assert np.isclose(by_source[0][c0], 1.0) and np.isclose(by_source[6][c1], 1.0)


def test_rest_t_pose_turns_an_a_pose_figure_back(tmp_path):
    from toolkit.canonical import canonical_skeleton
    from toolkit.ops.repose import repose_to_t_pose

    t_pose = io.read(FIGURE)
    # Make an A-pose figure: arms down 40 degrees, bound there.
    skel = t_pose.skeleton
    angles = np.zeros((1, skel.joint_count, 3))
    angles[0, skel.index("lShldr"), 2] = np.radians(-40)
    angles[0, skel.index("rShldr"), 2] = np.radians(40)
    clip = animation_from_euler(skel, np.zeros(1), angles, fps=25)
    from toolkit.ops.fk import forward_kinematics
    world = forward_kinematics(skel, clip)[0]
    posed_points = skin_asset(Asset(skeleton=skel, meshes=t_pose.meshes, skins=t_pose.skins, animations=(clip,)))[0][0]
    local = np.tile(np.eye(4), (skel.joint_count, 1, 1))
    pos = world[:, :3, 3]
    for i, p in enumerate(skel.parents):
        local[i, :3, 3] = pos[i] - (pos[p] if p >= 0 else 0)
    from dataclasses import replace
    from toolkit.model import Skeleton
    a_pose = Asset(skeleton=Skeleton(names=skel.names, parents=skel.parents, rest_local=local),
                   meshes=(replace(t_pose.meshes[0], points=posed_points),), skins=t_pose.skins)
    back, report = repose_to_t_pose(a_pose)
    assert any("lShldr by 40.0 degrees" in line for line in report)
    canon = canonical_skeleton().rest_positions()
    got = back.skeleton.rest_positions()
    for name in ("lForeArm", "rHand", "lMid3"):
        direction = got[skel.index(name)] - got[skel.index(name[0] + "Shldr")]
        expected = canon[skel.index(name)] - canon[skel.index(name[0] + "Shldr")]
        # (the fixture CR2 stores positions to 6 significant digits)
        assert np.allclose(direction / np.linalg.norm(direction), expected / np.linalg.norm(expected), atol=1e-5)
    rigid = t_pose.skins[0].weights[:, 0] > 1 - 1e-12
    assert np.max(np.abs(back.meshes[0].points[rigid] - t_pose.meshes[0].points[rigid])) < 1e-5
    # The option on the reader: the fixture is already a T-pose, so nothing turns.
    same = io.read(FIGURE, rest="t-pose")
    assert np.allclose(same.meshes[0].points, t_pose.meshes[0].points, atol=1e-5)


@pytest.mark.parametrize("value", ["1e200 0 0", "0 -1e7 0", "0 0 inf"])
def test_a_joint_position_beyond_any_figure_is_refused_with_its_line(tmp_path, value):
    """Finite but absurd coordinates (found by the fuzz test: 1e200 made a bone's squared length overflow) are a
    ReadError naming the actor, the statement and its line, not a numpy overflow further on."""
    text = (FIXTURES / "fuzz" / "cubes.cr2").read_text()
    assert "\tendPoint 1 0 0\n" in text
    bad = tmp_path / "bad.cr2"
    bad.write_text(text.replace("\tendPoint 1 0 0\n", f"\tendPoint {value}\n", 1))
    line = text[:text.index("\tendPoint 1 0 0\n")].count("\n") + 1
    with pytest.raises(ReadError, match=rf"line {line}: actor '\w+' endPoint .* is not a position"):
        io.read(bad, geometry=FIXTURES / "fuzz" / "cubes.obj", scale=1.0)
    (tmp_path / "ok.cr2").write_text(text)
    io.read(tmp_path / "ok.cr2", geometry=FIXTURES / "fuzz" / "cubes.obj", scale=1.0)   # the file as it was reads
