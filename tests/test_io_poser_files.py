"""Poser files in the shapes Poser and its users write them: several top-level blocks, Poser 11 characters
with control objects, weight maps and valueOp keys, props with their own geometry, Poser 4 ``angles`` zones,
and pose files saved from another figure."""
import json
from pathlib import Path

import numpy as np

from conftest import FIXTURES
from toolkit import io
from toolkit.cli import main
from toolkit.io.poser import parse_figure, pose_onto, read_pose
from toolkit.io.poser_zones import angle_zone, smoothstep, zone_angles
from toolkit.model import Asset
from toolkit.ops.fk import animation_from_euler
from toolkit.ops.lbs import skin_asset

FIGURE = FIXTURES / "poser" / "Runtime" / "Libraries" / "Character" / "toolkit" / "humanoid.cr2"
FIGURE_OBJ = FIXTURES / "poser" / "Runtime" / "Geometries" / "toolkit" / "humanoid.obj"
RINGS = (0.0, 0.5, 0.9, 1.0, 1.1, 1.5, 2.0, 2.5, 3.0)  # x of the tube's vertex rings; parts c0 | c1 | c2 at 1 and 2


def tube_obj() -> str:
    """A square tube along +X from 0 to 3, grouped c0 [0, 1], c1 [1, 2], c2 [2, 3]; rings shared at the joints."""
    corners = ((0.2, 0.2), (-0.2, 0.2), (-0.2, -0.2), (0.2, -0.2))
    lines = [f"v {x} {y} {z}" for x in RINGS for y, z in corners]
    for group, (lo, hi) in (("c0", (0, 1)), ("c1", (1, 2)), ("c2", (2, 3))):
        lines.append(f"g {group}")
        for r in range(len(RINGS) - 1):
            if lo <= (RINGS[r] + RINGS[r + 1]) / 2 <= hi:
                for k in range(4):
                    a, b = r * 4 + k + 1, r * 4 + (k + 1) % 4 + 1
                    lines.append(f"f {a} {b} {b + 4} {a + 4}")
    return "\n".join(lines) + "\n"


def channel(kind: str, name: str, *body: str) -> str:
    return f"\t\t{kind} {name}\n\t\t\t{{\n\t\t\tname {name}\n\t\t\tinitValue 0\n\t\t\tkeys\n\t\t\t\t{{\n" \
           f"\t\t\t\tstatic 0\n\t\t\t\tk 0 0\n\t\t\t\t}}\n" + "".join(f"\t\t\t{b}\n" for b in body) + "\t\t\t}\n"


def rotations(order: str = "XZY") -> str:
    return "".join(channel(f"rotate{a}", f"{a.lower()}rot") for a in order)


def chain_cr2(*, version: str = "4.01", zones: dict[str, str] | None = None, extra_top: str = "",
              extra_actor: dict[str, str] | None = None, extra_figure: str = "", split: bool = False,
              geometry: str = ":Runtime:Geometries:chain:tube.obj") -> str:
    """A three-part chain figure BODY -> c0 -> c1 -> c2 along +X (1 PNU each), Poser 4 layout."""
    zones, extra_actor = zones or {}, extra_actor or {}
    first = [f"{{\nversion\n\t{{\n\tnumber {version}\n\t}}\nfigureResFile {geometry}\nactor BODY:1\n\t{{\n\t}}\n"]
    for name in ("c0", "c1", "c2"):
        first.append(f"actor {name}:1\n\t{{\n\tstorageOffset 0 0 0\n\tgeomHandlerGeom 13 {name}\n\t}}\n")
    second = [f"figureResFile {geometry}\nactor BODY:1\n\t{{\n\tname BODY\n\tparent UNIVERSE\n\torigin 0 0 0\n\t}}\n"]
    for i, name in enumerate(("c0", "c1", "c2")):
        parent = "BODY" if i == 0 else f"c{i - 1}"
        second.append(f"actor {name}:1\n\t{{\n\tname {name}\n\ton\n\tbend 1\n\tparent {parent}:1\n"
                      f"{extra_actor.get(name, '')}\tchannels\n\t\t{{\n{zones.get(name, '')}{rotations()}\t\t}}\n"
                      f"\tendPoint {i + 1} 0 0\n\torigin {i} 0 0\n\torientation 0 0 0\n\t}}\n")
    figure = ("figure\n\t{\n\tname chain\n\troot BODY:1\n\taddChild c0:1\n\t\tBODY:1\n\taddChild c1:1\n\t\tc0:1\n"
              f"\taddChild c2:1\n\t\tc1:1\n\tweld c1:1\n\t\tc0:1\n{extra_figure}\t}}\n")
    if split:  # the first pass in a block of its own, then the definitions
        return "".join(first) + extra_top + "}\n{\n" + "".join(second) + figure + "}\n"
    return "".join(first) + extra_top + "".join(second) + figure + "}\n"


def write_figure(root: Path, text: str, name: str = "chain.cr2") -> Path:
    obj = root / "Runtime" / "Geometries" / "chain" / "tube.obj"
    obj.parent.mkdir(parents=True, exist_ok=True)
    obj.write_text(tube_obj())
    cr2 = root / "Runtime" / "Libraries" / "Character" / name
    cr2.parent.mkdir(parents=True, exist_ok=True)
    cr2.write_text(text)
    return cr2


def dense_by_position(asset: Asset) -> dict[tuple[float, float, float], np.ndarray]:
    mesh, skin = asset.meshes[0], asset.skins[0]
    dense = skin.dense(asset.skeleton.joint_count)
    return {tuple(np.round(p, 6)): dense[v] for v, p in enumerate(mesh.points)}


# --- several top-level blocks ----------------------------------------------------------------


def test_a_figure_in_two_top_level_blocks_reads_like_one(tmp_path):
    one = io.read(write_figure(tmp_path / "a", chain_cr2()), scale=1.0)
    two = io.read(write_figure(tmp_path / "b", chain_cr2(split=True)), scale=1.0)
    assert two.skeleton.names == one.skeleton.names == ("c0", "c1", "c2")
    assert two.skeleton.parents.tolist() == [-1, 0, 1]
    assert np.allclose(two.skins[0].dense(3), one.skins[0].dense(3))


def test_the_bundled_figure_concatenated_with_a_pose_block_still_reads(tmp_path):
    text = FIGURE.read_bytes().decode("latin-1")
    path = tmp_path / "Runtime" / "Libraries" / "both.cr2"
    path.parent.mkdir(parents=True)
    path.write_bytes((text + "{\r\nversion\r\n\t{\r\n\tnumber 4.01\r\n\t}\r\nthighLength 0.17\r\n"
                      "figure\r\n\t{\r\n\t}\r\n}\r\n").encode("latin-1"))
    asset = io.read(path, geometry=FIGURE_OBJ)
    assert asset.skeleton.names == io.read(FIGURE).skeleton.names


def real_style_pose(actors: dict[str, dict[str, float]], *, second_block_actor: str = "") -> str:
    """A Poser 4 pose file as Poser writes it: the pose, then a ``{ version thighLength figure { } }`` block."""
    out = ["{\r\n\r\nversion\r\n\t{\r\n\tnumber 4.01\r\n\t}\r\n"]
    for name, values in actors.items():
        out.append(f"actor {name}:1\r\n\t{{\r\n\tchannels\r\n\t\t{{\r\n")
        for kind, value in values.items():
            out.append(f"\t\t{kind} {kind[-1].lower()}{'rot' if kind.startswith('rotate') else 'tran'}\r\n"
                       f"\t\t\t{{\r\n\t\t\tkeys\r\n\t\t\t\t{{\r\n\t\t\t\tstatic  0\r\n\t\t\t\tk  0  {value:g}\r\n"
                       f"\t\t\t\t}}\r\n\t\t\t}}\r\n")
        out.append("\t\t}\r\n\t}\r\n")
    out.append("}\r\n{\r\nversion\r\n\t{\r\n\tnumber 4.01\r\n\t}\r\nthighLength 0.1714\r\n" + second_block_actor +
               "figure\r\n\t{\r\n\t}\r\n}\r\n")
    return "".join(out)


def test_pose_file_with_two_top_level_blocks_merges_actors_by_name(tmp_path):
    path = tmp_path / "stride.pz2"
    path.write_text(real_style_pose(
        {"hip": {"rotateY": 10, "rotateZ": 0, "rotateX": -5}, "lThigh": {"rotateY": 0, "rotateZ": 0, "rotateX": -30},
         "lowerJaw": {"rotateX": 4}, "GoalCenterOfMass": {"translateX": 0}},
        second_block_actor="actor lThigh:1\r\n\t{\r\n\tchannels\r\n\t\t{\r\n\t\trotateX xrot\r\n\t\t\t{\r\n"
                           "\t\t\tkeys\r\n\t\t\t\t{\r\n\t\t\t\tk  0  -40\r\n\t\t\t\t}\r\n\t\t\t}\r\n\t\t}\r\n\t}\r\n"),
        newline="")
    tracks = read_pose(path)
    assert np.isclose(tracks.channel("hip", "ry")[0], 10) and np.isclose(tracks.channel("hip", "rx")[0], -5)
    assert np.isclose(tracks.channel("lThigh", "rx")[0], -40)  # the later block's channel replaces the earlier
    assert tracks.order_of("hip") == "XZY"
    assert set(tracks.metadata["not_applied"]) == {"lowerJaw", "GoalCenterOfMass"}


def test_a_two_block_pose_from_another_figure_onto_the_bundled_figure_through_the_cli(tmp_path, capsys):
    path = tmp_path / "v4.pz2"
    path.write_text(real_style_pose({"hip": {"rotateY": 15}, "lShldr": {"rotateZ": -40}, "rThigh": {"rotateX": -20},
                                     "lowerJaw": {"rotateX": 6}, "lBreast": {"rotateX": 2}}), newline="")
    out = tmp_path / "posed.glb"
    assert main(["convert", str(FIGURE), "--motion", str(path), "-o", str(out)]) == 0
    assert "pose: 3 actors applied; not applied: lowerJaw, lBreast" in capsys.readouterr().out
    clip = io.read(out).animations[0]
    assert clip.frame_count == 1


# --- a Poser 11 character: control objects, weight maps, valueOp keys -----------------------

POSER11_TOP = """morphBinaryFile :Runtime:Geometries:chain:chain.pmd
controlProp CenterOfMass:1
	{
	}
controlHandleProp c2Con:1
	{
	}
"""
POSER11_CONTROLS = """controlProp CenterOfMass:1
	{
	name CenterOfMass
	parent BODY:1
	}
controlHandleProp c2Con:1
	{
	name c2Con
	parent UNIVERSE
	channels
		{
		translateX xtran { keys { k 0 0 } }
		}
	}
magnetDeformerProp Mag1:1
	{
	name Mag1
	parent c1:1
	}
light LIGHT_1
	{
	}
camera MAIN_CAMERA
	{
	}
"""
C1_ZONES_P11 = channel("jointZ", "jointz", "otherActor c0:1", "center 1 0 0", "zones", "\t{",
                       "\tweightmapzone", "\t\t{", "\t\tactive 1", "\t\tmath 2", "\t\tmapname c1_bend", "\t\t}",
                       "\t}", "primaryParm jointz", "useBulgeMapLeft 0")
JCM = channel("targetGeom", "PBMCC_01", "indexes 0", "numbDeltas 0", "useBinaryMorph 1",
              "valueOpKey", "\tFigure 1", "\tc1:1", "\tzrot", "beginValueKeys", "\tvalueKey 0 0",
              "\tvalueKey 89 1", "endValueKeys", "valueOpTimes", "\tFigure 1", "\tc0:1", "\tPBMCC_01",
              "valueOpDeltaAdd", "\tFigure 1", "\tc0:1", "\txrot", "deltaAddDelta 0.5")
# c0's group-local vertices, OBJ order: rings 0, 0.5, 0.9, 1.0 (4 each); 8-11 at x = 0.9, 12-15 at x = 1.0.
C0_WEIGHT_MAP = """	weightMap c1_bend
		{
		numbVerts 3
		v 8 0.25
		v 12 0.5
		v 13 0.5
		}
	weightMap bulgeLeft_jointz
		{
		numbVerts 0
		}
"""


# The same map's values on c1's own vertices (rings 1.0, 1.1, 1.5, 2.0): 1 but for local 0 (x = 1.0) and 4 (x = 1.1).
C1_WEIGHT_MAP = "\tweightMap c1_bend\n\t\t{\n\t\tnumbVerts 16\n" + "".join(
    f"\t\tv {k} {0.5 if k == 0 else 0.8 if k == 4 else 1}\n" for k in range(16)) + "\t\t}\n"


def poser11_cr2() -> str:
    return chain_cr2(version="11\n\tbuild 39993", zones={"c1": C1_ZONES_P11, "c0": JCM}, extra_top=POSER11_TOP,
                     extra_actor={"c0": C0_WEIGHT_MAP, "c1": C1_WEIGHT_MAP},
                     extra_figure="\taddChild c2Con:1\n\t\tc2:1\n\taddChild Mag1:1\n\t\tc1:1\n"
                                  "\tinkyChain c2Chain\n\t\t{\n\t\taddLink c2:1\n\t\tgoal c2Con:1\n\t\t}\n"
                                  "\tskinType 3\n").replace("figure\n\t{", POSER11_CONTROLS + "figure\n\t{", 1)


def test_poser11_character_with_controls_weight_maps_and_valueops(tmp_path):
    cr2 = write_figure(tmp_path, poser11_cr2())
    figure = parse_figure(cr2)
    assert figure.version == "11"
    assert set(figure.controls) >= {"controlProp CenterOfMass", "controlHandleProp c2Con",
                                    "magnetDeformerProp Mag1", "light LIGHT_1", "camera MAIN_CAMERA"}
    asset = io.read(cr2, scale=1.0)
    skel = asset.skeleton
    assert skel.names == ("c0", "c1", "c2") and skel.parents.tolist() == [-1, 0, 1]
    report = " ".join(asset.metadata["report"])
    assert "skipped non-bone items: " in report and "controlHandleProp c2Con" in report
    assert "1 joint-driven morphs (valueOp keys)" in report
    assert skel.metadata["joint_zones"][1] == "weight map"
    weights = dense_by_position(asset)
    c0, c1 = 0, 1
    # The map's values on c0's vertices (x = 0.9 local 8 -> 0.25; x = 1.0 locals 12, 13 -> 0.5), others 0.
    assert np.isclose(weights[(0.9, 0.2, 0.2)][c1], 0.25) and np.isclose(weights[(0.9, -0.2, 0.2)][c1], 0.0)
    assert np.isclose(weights[(0.5, 0.2, 0.2)][c0], 1.0)
    # On c1's own part its actor's copy of the map: 0.8 at x = 1.1 (local 4), the rest of the weight on c0.
    assert np.isclose(weights[(1.1, 0.2, 0.2)][c1], 0.8) and np.isclose(weights[(1.1, 0.2, 0.2)][c0], 0.2)
    assert np.isclose(weights[(1.5, 0.2, 0.2)][c1], 1.0)
    # x = 1.0 is in both parts: the mean of c0's map (local 12, 13, 14: 0.5, 0.5, none) and c1's (0.5, 1, 1).
    assert np.isclose(weights[(1.0, 0.2, 0.2)][c1], 0.5) and np.isclose(weights[(1.0, -0.2, 0.2)][c1], 0.75)
    assert np.isclose(weights[(1.0, -0.2, -0.2)][c1], 0.5)


def test_poser11_character_converts_through_the_cli(tmp_path, capsys):
    from gltf_validator import assert_valid

    cr2 = write_figure(tmp_path, poser11_cr2())
    out = tmp_path / "p11.glb"
    assert main(["convert", str(cr2), "-o", str(out), "--scale", "1"]) == 0
    assert_valid(out)
    assert main(["info", str(cr2)]) == 0
    assert "c2Con" in capsys.readouterr().out


# --- props with geometry of their own ------------------------------------------------------

HAT_OBJ = "v -0.1 0 -0.1\nv 0.1 0 -0.1\nv 0 0.3 0\nv 0 0 0.1\nf 1 2 3\nf 2 4 3\nf 4 1 3\n"
PROPS_TOP = """prop hat:1
	{
	storageOffset 0 0.3487 0
	objFileGeom 0 0 :Runtime:Geometries:chain:hat.obj
	}
hairProp tuft:1
	{
	storageOffset 0 0.3487 0
	geomCustom
		{
		numbVerts 3
		numbTVerts 0
		numbTSets 0
		numbElems 1
		numbSets 3
		v 1.5 0.2 0
		v 1.6 0.4 0
		v 1.4 0.4 0
		f 1 2 3
		}
	}
prop ghost:1
	{
	storageOffset 0 0.3487 0
	objFileGeom 0 0 :Runtime:Geometries:chain:missing.obj
	}
actor horn:1
	{
	storageOffset 0 0 0
	objFileGeom 0 0 :Runtime:Geometries:chain:hat.obj
	}
"""
PROPS_DEF = """prop hat:1
	{
	name hat
	on
	parent c2:1
	channels
		{
		translateX xtran { keys { k 0 3 } }
		translateY ytran { keys { k 0 0.2 } }
		}
	origin 3 0.2 0
	}
hairProp tuft:1
	{
	name tuft
	smartparent c1:1
	}
prop ghost:1
	{
	name ghost
	parent c0:1
	}
actor horn:1
	{
	name horn
	parent c2:1
	endPoint 3.3 0 0
	origin 3 0 0
	}
"""


def test_props_with_their_own_geometry_ride_rigidly_on_their_parent_joint(tmp_path):
    text = chain_cr2(extra_top=PROPS_TOP).replace("figure\n\t{", PROPS_DEF + "figure\n\t{", 1)
    cr2 = write_figure(tmp_path, text)
    (tmp_path / "Runtime" / "Geometries" / "chain" / "hat.obj").write_text(HAT_OBJ)
    asset = io.read(cr2, scale=1.0)
    names = [m.name for m in asset.meshes]
    assert names == ["body", "hat", "tuft", "horn"]  # horn: an actor with an OBJ of its own
    assert asset.skeleton.names == ("c0", "c1", "c2", "horn")
    assert asset.skins[3].joint_indices.ravel().tolist() == [3] * asset.meshes[3].vertex_count
    report = " ".join(asset.metadata["report"])
    assert "props left out: prop ghost" in report and "missing.obj" in report
    hat, tuft = asset.meshes[1], asset.meshes[2]
    assert np.allclose(hat.points[:, 0].mean(), 3.0, atol=0.05) and np.isclose(hat.points[:, 1].min(), 0.2)
    assert asset.skins[1].joint_indices.ravel().tolist() == [2] * hat.vertex_count
    assert asset.skins[2].joint_indices.ravel().tolist() == [1] * tuft.vertex_count
    # Bending c2 carries the hat rigidly: distances inside it are kept.
    skel = asset.skeleton
    angles = np.zeros((1, skel.joint_count, 3))
    angles[0, 2, 2] = np.radians(60)
    clip = animation_from_euler(skel, np.zeros(1), angles, fps=25)
    posed = skin_asset(Asset(skeleton=skel, meshes=asset.meshes, skins=asset.skins, animations=(clip,)))
    moved_hat, moved_tuft, moved_horn = posed[1][0], posed[2][0], posed[3][0]
    d = lambda p: np.linalg.norm(p[:, None] - p[None], axis=2)  # noqa: E731
    assert np.allclose(d(moved_hat), d(hat.points)) and not np.allclose(moved_hat, hat.points)
    assert np.allclose(moved_tuft, tuft.points)  # c1 did not move
    assert np.allclose(d(moved_horn), d(asset.meshes[3].points)) and not np.allclose(moved_horn, asset.meshes[3].points)
    out = tmp_path / "props.glb"
    assert main(["convert", str(cr2), "-o", str(out), "--scale", "1"]) == 0
    from gltf_validator import assert_valid

    assert_valid(out)
    assert [m.name for m in io.read(out).meshes] == names


# --- Poser 4 angles zones --------------------------------------------------------------------


def test_zone_angle_planes_and_the_local_frame():
    pts = np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0], [0, 0, -1]], float)
    eye = np.eye(3)
    assert np.allclose(zone_angles(pts, np.zeros(3), eye, "Z")[[0, 2]], [90, 0])       # atan2(y, x)
    assert np.allclose(zone_angles(pts, np.zeros(3), eye, "Y")[[1, 2]], [90, 0])       # atan2(z, x)
    assert np.allclose(zone_angles(pts, np.zeros(3), eye, "X")[[0, 3]], [90, 0])       # atan2(y, -z)
    # An orientation turning the joint's X onto the world's +Y: a point up the bone is at angle 0.
    quarter = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], float)
    assert np.isclose(zone_angles(pts[:1], np.zeros(3), quarter, "Z")[0], 0)


def test_angle_zone_ramps_between_the_four_lines():
    # A = 135, B = 45, C = -45, D = 225: inclusion -45..45 (child, +X), exclusion 135..225 (parent, -X).
    theta = np.radians([0, 44, 90, 134, 180, -90, -60])
    pts = np.stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)], axis=1)
    w = angle_zone(pts, np.zeros(3), np.eye(3), "Z", (135, 45, -45, 225))
    expected = [1, 1, smoothstep(np.array(0.5)), smoothstep(np.array(1 / 90)), 0, smoothstep(np.array(0.5)),
                smoothstep(np.array(75 / 90))]
    assert np.allclose(w, expected)
    # The mirrored (right-side) form, as PHF writes it: 180 - angle, in reverse order (lForeArm 151.734 29.875
    # -20.599 204.255, rForeArm -24.255 -159.401 -209.875 28.266).
    mirrored = pts * [-1, 1, 1]
    assert np.allclose(angle_zone(mirrored, np.zeros(3), np.eye(3), "Z", (-45, -135, -225, 45)), expected)


C1_ANGLES = (channel("jointZ", "jointz", "otherActor c0:1", "center 1 0 0", "angles 135 45 -45 225",
                     "doBulge 1", "posBulgeLeft 0.01", "posBulgeRight 0", "negBulgeLeft 0", "negBulgeRight 0")
             + channel("jointY", "jointy", "otherActor c0:1", "center 1 0 0")
             + channel("twistX", "twistx", "otherActor c0:1", "center 1 0 0", "startPt 1", "endPt 2"))


def test_angles_zones_weight_both_sides_of_the_joint(tmp_path):
    asset = io.read(write_figure(tmp_path, chain_cr2(zones={"c1": C1_ANGLES})), scale=1.0)
    assert asset.skeleton.metadata["joint_zones"] == ["falloff", "angles", "falloff"]
    weights = dense_by_position(asset)

    def child(x, y):
        theta = np.degrees(np.arctan2(y, x - 1.0))
        return float(angle_zone(np.array([[x, y, 0.0]]), np.array([1.0, 0, 0]), np.eye(3), "Z",
                                (135, 45, -45, 225))[0]), theta

    for x in (0.5, 0.9, 1.1, 1.5):
        for y in (0.2, -0.2):
            w, theta = child(x, y)
            got = weights[(x, y, 0.2)][1]
            if x < 1:   # the parent's part: c1's zone weight reaches into it
                assert np.isclose(got, w), (x, y, theta)
            else:       # c1's own part: the rest of the zone goes to c0
                assert np.isclose(got, w) and np.isclose(weights[(x, y, 0.2)][0], 1 - w), (x, y)
    assert np.isclose(weights[(0.5, 0.2, 0.2)][1], 0) and 0 < weights[(0.9, 0.2, 0.2)][1] < 1
    assert 0 < weights[(1.1, 0.2, 0.2)][1] < 1 and np.isclose(weights[(1.5, 0.2, 0.2)][1], 1)
    # Without angles the weights fall off along the bone instead: not the zone's.
    plain = dense_by_position(io.read(tmp_path / "Runtime" / "Libraries" / "Character" / "chain.cr2", scale=1.0,
                                      angles=False))
    assert not np.isclose(plain[(0.9, 0.2, 0.2)][1], weights[(0.9, 0.2, 0.2)][1])


def test_angles_figure_through_the_cli(tmp_path, capsys):
    cr2 = write_figure(tmp_path, chain_cr2(zones={"c1": C1_ANGLES}))
    assert main(["convert", str(cr2), "-o", str(tmp_path / "a.usda"), "--scale", "1"]) == 0
    bad = write_figure(tmp_path / "bad", chain_cr2(zones={"c1": C1_ANGLES.replace("angles 135 45", "angles nan 45")}))
    assert main(["convert", str(bad), "-o", str(tmp_path / "b.usda")]) == 2
    assert "actor 'c1' jointZ angles is not finite" in capsys.readouterr().err
    assert not (tmp_path / "b.usda").exists()


# --- PHF-LoRes ---------------------------------------------------------------------------------

LEFT_ARM_BELOW_ELBOW = {"lForeArm", "lHand"} | {f"l{f}{k}" for f in ("Thumb", "Index", "Mid", "Ring", "Pinky")
                                               for k in (1, 2, 3)}


def group_vertices(mesh, name):
    return np.unique(mesh.faces[mesh.face_groups == mesh.group_names.index(name)].reshape(-1))


def test_phf_elbow_uses_its_angles_zones(shared_assets):
    from test_io_poser import moved_groups_when_bending

    cr2 = shared_assets / "poser" / "PHF-LoRes.cr2"
    asset = io.read(cr2)
    skel, mesh = asset.skeleton, asset.meshes[0]
    zones = dict(zip(skel.names, skel.metadata["joint_zones"]))
    assert zones["lForeArm"] == zones["rForeArm"] == zones["lHand"] == "angles"
    assert zones["lShin"] == "angles+spheres" and zones["lShldr"] == "spheres"
    hits = moved_groups_when_bending(asset, "lForeArm")
    assert set(hits) - {"lShldr"} == LEFT_ARM_BELOW_ELBOW
    # The upper arm moves only in lForeArm's blend region: near the elbow, on the forearm's side.
    upper = group_vertices(mesh, "lShldr")
    w = asset.skins[0].dense(skel.joint_count)[upper, skel.index("lForeArm")]
    moved = w > 1e-7
    rest = skel.rest_positions()
    elbow, shoulder = rest[skel.index("lForeArm")], rest[skel.index("lShldr")]
    along = (mesh.points[upper] - elbow) @ ((elbow - shoulder) / np.linalg.norm(elbow - shoulder))  # m past the elbow
    assert hits["lShldr"] == moved.sum() and 0 < moved.sum() < upper.size / 2
    assert along[moved].min() > -0.09 and w[along < -0.05].max() < 0.05 and w.max() < 0.8
    # The weights differ from the falloff along the bone the reader used before.
    before = io.read(cr2, angles=False)
    w_before = before.skins[0].dense(skel.joint_count)[upper, skel.index("lForeArm")]
    assert np.abs(w - w_before).max() > 0.2


def test_phf_takes_a_real_style_pose_file_with_two_blocks(shared_assets, tmp_path, capsys):
    pose = {"BODY": {"translateX": 0, "translateY": 0, "translateZ": 0},
            "hip": {"translateY": -0.01, "rotateY": 10, "rotateZ": 5, "rotateX": -8},
            "abdomen": {"rotateY": 5, "rotateZ": 0, "rotateX": 10}, "chest": {"rotateY": -5, "rotateZ": 3, "rotateX": 8},
            "neck": {"rotateX": -10}, "head": {"rotateY": 20},
            "lCollar": {"rotateZ": -5}, "lShldr": {"rotateX": 0, "rotateY": 20, "rotateZ": -60},
            "rShldr": {"rotateX": 0, "rotateY": -20, "rotateZ": 60}, "lForeArm": {"rotateX": 0, "rotateZ": 0,
                                                                               "rotateY": -50},
            "lThigh": {"rotateY": 0, "rotateZ": -5, "rotateX": -40}, "rThigh": {"rotateX": 30},
            "lShin": {"rotateX": 60}, "rShin": {"rotateX": 20}, "lFoot": {"rotateX": -10},
            "lButtock": {"rotateX": 3}, "upperJaw": {"rotateX": 1}, "lowerJaw": {"rotateX": 5},
            "lEye": {"rotateY": 4}, "CenterOfMass": {"translateY": 0.3}, "GoalCenterOfMass": {"translateY": 0.3}}
    path = tmp_path / "stride.pz2"
    path.write_text(real_style_pose(pose), newline="")
    from toolkit.cli.convert import apply_motion

    figure = io.read(shared_assets / "poser" / "PHF-LoRes.cr2")
    posed_asset, report = apply_motion(figure, path, fps=30, compensation="none")
    assert set(report["pose"]["not_applied"]) == {"lButtock", "upperJaw", "lowerJaw", "lEye", "CenterOfMass",
                                                  "GoalCenterOfMass"}
    assert report["pose"]["applied"]["hip"] == "hip"
    mesh = figure.meshes[0]
    posed = skin_asset(posed_asset)[0][0]
    moved = np.linalg.norm(posed - mesh.points, axis=1) > 1e-4
    for part in ("hip", "abdomen", "chest", "neck", "head", "lShldr", "rShldr", "lForeArm", "lThigh", "rThigh",
                 "lShin", "rShin", "lFoot"):
        assert moved[group_vertices(mesh, part)].all(), part
    # OpenUSD's own skinning of the written figure agrees with ours, angles zones and all.
    from toolkit.io.usd import time_codes
    from usd_reference import baked_points

    usda = tmp_path / "posed.usda"
    io.write(posed_asset, usda)
    clip = posed_asset.animations[0]
    usd_points = baked_points(usda, time_codes(clip.times, clip.fps).tolist()[:1])["body"]
    assert np.max(np.abs(usd_points[0] - posed)) < 1e-5
    out = tmp_path / "posed.glb"
    assert main(["convert", str(shared_assets / "poser" / "PHF-LoRes.cr2"), "--motion", str(path), "-o", str(out),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert "upperJaw" in summary["drift"]["pose"]["not_applied"]
    assert main(["convert", str(shared_assets / "poser" / "PHF-LoRes.cr2"), "--motion", str(path), "-o", str(out)]) == 0
    assert "not applied: " in capsys.readouterr().out


def test_a_pose_onto_a_figure_without_some_joints_applies_the_rest(tmp_path):
    from toolkit.model import Skeleton

    path = tmp_path / "p.pz2"
    path.write_text(real_style_pose({"hip": {"rotateY": 10}, "lShldr": {"rotateZ": -30}, "tail1": {"rotateX": 5}}),
                    newline="")
    tracks = read_pose(path)
    skeleton = Skeleton(names=("BODY", "hip", "abdomen"), parents=(-1, 0, 1),
                        rest_local=np.tile(np.eye(4), (3, 1, 1)))
    cut, report = pose_onto(skeleton, tracks)
    assert cut.joints == ("hip",)
    assert set(report["not_applied"]) == {"lShldr", "tail1"} and report["missing"] == ["abdomen"]


def test_phf_angles_conventions_put_each_side_of_its_joints_where_the_zones_say(shared_assets):
    """The evidence for the angle conventions of toolkit.io.poser_zones (docs/poser.md): 94 % on PHF."""
    from toolkit.io.obj import parse_obj, to_mesh
    from toolkit.transforms import euler_to_matrix

    figure = parse_figure(shared_assets / "poser" / "PHF-LoRes.cr2")
    mesh = to_mesh(parse_obj(shared_assets / "poser" / "PHFemaleLowRes.obj"), scale=1.0)
    wrong = total = 0
    for actor in figure.actors.values():
        parent = figure.actors.get(actor.parent) if actor.parent else None
        if actor.group is None or parent is None or parent.group is None:
            continue
        frame = euler_to_matrix(np.radians(actor.orientation), actor.rotation_order)
        for zone in actor.zones:
            if zone.kind != "joint" or zone.angles is None:
                continue
            for group, side in ((actor.group, 1.0), (parent.group, 0.0)):
                pts = mesh.points[group_vertices(mesh, group)]
                pts = pts[np.linalg.norm(pts - zone.center, axis=1) < 0.05]
                w = angle_zone(pts, zone.center, frame, zone.axis, zone.angles)
                wrong += int(np.sum(np.abs(w - side) == 1.0))
                total += len(pts)
    print(f"{1 - wrong / total:.1%} of {total} vertices near PHF's angles joints on their side")
    assert total > 30000 and wrong / total < 0.06


# --- a pose turns each joint as the target figure does: its channel order, its orientation --------------

SPINE = {"c0": "hip", "c1": "abdomen", "c2": "chest"}


def spine_figure(root: Path, *, abdomen_orientation: str = "0 0 0") -> Path:
    """The chain figure with canonical names (hip -> abdomen -> chest along +X, channels XZY) and the
    abdomen's joint axes turned by ``abdomen_orientation`` (degrees)."""
    text = chain_cr2().replace("\tendPoint 2 0 0\n\torigin 1 0 0\n\torientation 0 0 0",
                               f"\tendPoint 2 0 0\n\torigin 1 0 0\n\torientation {abdomen_orientation}")
    obj = tube_obj()
    for old, new in SPINE.items():
        text, obj = text.replace(old, new), obj.replace(f"g {old}", f"g {new}")
    cr2 = write_figure(root, text.replace("tube.obj", "spine.obj"), name="spine.cr2")
    (cr2.parents[2] / "Geometries" / "chain" / "spine.obj").write_text(obj)
    return cr2


def posed_points(cr2: Path, pose: dict[str, dict[str, float]], tmp_path: Path) -> tuple[np.ndarray, np.ndarray]:
    from dataclasses import replace

    from toolkit.ops.bake import bake_motion

    path = tmp_path / "pose.pz2"
    path.write_text(real_style_pose(pose), newline="")
    figure = io.read(cr2, scale=1.0)
    tracks, _ = pose_onto(figure.skeleton, read_pose(path))
    clip, _ = bake_motion(figure.skeleton, tracks, name="pose", relative_to="figure")
    return figure.meshes[0].points, skin_asset(replace(figure, animations=(clip,)))[0][0]


def test_a_pose_turns_a_joint_about_its_oriented_axes(tmp_path):
    # orientation 0 90 0 turns the abdomen's z axis onto world +x, the chain's direction: Poser's zrot 90 of the
    # abdomen then twists the chest about the chain instead of swinging it round world z.
    rest, posed = posed_points(spine_figure(tmp_path, abdomen_orientation="0 90 0"), {"abdomen": {"rotateZ": 90}},
                               tmp_path)
    tip = np.isclose(rest[:, 0], 3.0)
    assert tip.sum() == 4
    assert np.allclose(posed[tip, 0], 3.0, atol=1e-6)
    # a twist of 90 degrees about +x: (y, z) -> (-z, y)
    assert np.allclose(posed[tip, 1:], np.stack([-rest[tip, 2], rest[tip, 1]], axis=1), atol=1e-6)


def test_a_pose_applies_in_the_figure_channel_order_whatever_the_pose_file_lists(tmp_path):
    # The figure's channels are rotateX, rotateZ, rotateY (R = Ry Rz Rx); the pose lists zrot, then yrot only.
    rest, posed = posed_points(spine_figure(tmp_path), {"abdomen": {"rotateZ": 40, "rotateY": 30}}, tmp_path)
    c, s = np.cos(np.radians(40)), np.sin(np.radians(40))
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    ry = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    tip = np.isclose(rest[:, 0], 3.0)
    pivot = np.array([1.0, 0.0, 0.0])
    assert np.allclose(posed[tip], (rest[tip] - pivot) @ (ry @ rz).T + pivot, atol=1e-6)


def test_pose_saved_on_a_generic_figure_saved_at_rest_keeps_its_rest(tmp_path, capsys):
    # MappingCubes' trait: a figure whose actors are not canonical joints, saved with its BODY's translate
    # channels at 0; the generic rig has no BODY joint for those channels to drive.
    body = "\tchannels\n\t\t{\n" + "".join(channel(f"translate{a}", f"{a.lower()}tran") for a in "XYZ") + "\t\t}\n"
    text = chain_cr2().replace("\tparent UNIVERSE\n\torigin 0 0 0\n", "\tparent UNIVERSE\n" + body + "\torigin 0 0 0\n")
    cr2 = write_figure(tmp_path, text)
    out = tmp_path / "saved.glb"
    assert main(["convert", str(cr2), "--pose", "saved", "-o", str(out)]) == 0
    assert io.read(out).skeleton.names == ("c0", "c1", "c2")
    assert "pose: the figure was saved in its rest pose" in capsys.readouterr().out


def test_pose_saved_on_a_figure_without_rotate_channels_says_so(tmp_path, capsys):
    cr2 = write_figure(tmp_path, chain_cr2().replace(rotations(), ""))
    out = tmp_path / "saved.glb"
    assert main(["convert", str(cr2), "--pose", "saved", "-o", str(out)]) == 0
    assert "pose: the figure was saved in its rest pose" in capsys.readouterr().out


def test_a_hand_pose_file_drives_the_fingers(tmp_path, capsys):
    # Poser's hand library holds pose files named .hd2 (gzipped .hdz): the same grammar, hand actors only.
    import gzip

    text = real_style_pose({f"lIndex{i}": {"rotateX": 0, "rotateY": 0, "rotateZ": -30} for i in (1, 2, 3)})
    (tmp_path / "fist.hd2").write_text(text, newline="")
    (tmp_path / "fist.hdz").write_bytes(gzip.compress(text.encode("latin-1")))
    for name in ("fist.hd2", "fist.hdz"):
        out = tmp_path / f"{name}.glb"
        assert main(["convert", str(FIGURE), "--motion", str(tmp_path / name), "-o", str(out)]) == 0
        assert "pose: 3 actors applied" in capsys.readouterr().out
        back = io.read(out)
        turned = np.abs(back.animations[0].rotations[0, :, 3]) < 0.99   # about 30 degrees
        assert [back.skeleton.names[j] for j in np.nonzero(turned)[0]] == ["lIndex1", "lIndex2", "lIndex3"]


def test_quoted_geometry_paths_with_spaces(tmp_path):
    # Poser writes a path with spaces in double quotes: figureResFile ":Runtime:Geometries:My Chain:tube.obj".
    quoted = '":Runtime:Geometries:My Chain:tube.obj"'
    top = 'prop hat:1\n\t{\n\tobjFileGeom 0 0 ":Runtime:Geometries:My Chain:hat.obj"\n\t}\n'
    cr2 = write_figure(tmp_path, chain_cr2(geometry=quoted, extra_top=top))
    folder = tmp_path / "Runtime" / "Geometries" / "My Chain"
    folder.mkdir()
    (tmp_path / "Runtime" / "Geometries" / "chain" / "tube.obj").rename(folder / "tube.obj")
    (folder / "hat.obj").write_text(HAT_OBJ)
    asset = io.read(cr2, scale=1.0)
    assert [m.name for m in asset.meshes] == ["body", "hat"]
    assert asset.meshes[0].vertex_count == len(RINGS) * 4
