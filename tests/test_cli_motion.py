import json

import numpy as np
import pygltflib

from conftest import FIXTURES
from gltf_validator import assert_valid
from toolkit import io
from toolkit.cli import main
from toolkit.ops.lbs import skin_asset
from usd_reference import baked_points, validation_errors

FIGURE = FIXTURES / "poser" / "Runtime" / "Libraries" / "Character" / "toolkit" / "humanoid.cr2"
WAVE = FIXTURES / "motions" / "wave.csv"


def test_figure_with_motion_to_gltf_and_usd_deforms_identically(tmp_path, capsys):
    glb, usda = tmp_path / "wave.glb", tmp_path / "wave.usda"
    assert main(["convert", str(FIGURE), "--motion", str(WAVE), "--fps", "25", "-o", str(glb), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["animations"][0]["frames"] == 201 and summary["animations"][0]["duration"] == 8.0
    assert summary["drift"]["compensation"] == "foot-lock"
    assert summary["drift"]["after"]["foot_skate_m"] <= summary["drift"]["before"]["foot_skate_m"]
    assert_valid(glb)
    doc = pygltflib.GLTF2.load(str(glb))
    anim = doc.animations[0]
    assert {doc.accessors[s.input].count for s in anim.samplers} == {201}
    assert doc.accessors[anim.samplers[0].input].max[0] == 8.0
    assert main(["convert", str(FIGURE), "--motion", str(WAVE), "-o", str(usda)]) == 0
    assert validation_errors(usda) == []
    clip = io.read(glb).animations[0]
    codes = [float(c) for c in np.arange(0, 201, 20)]
    usd_points = baked_points(usda, codes)["body"]
    ours = skin_asset(io.read(glb))[0][[int(c) for c in codes]]
    assert np.max(np.abs(usd_points - ours)) < 1e-5
    assert clip.fps == 25


def test_motion_options_are_checked(tmp_path, capsys):
    out = tmp_path / "x.glb"
    assert main(["convert", str(FIGURE), "--motion", str(WAVE), "--fps", "60", "-o", str(out)]) == 2
    assert "outside 24..30" in capsys.readouterr().err
    assert main(["convert", str(FIGURE), "--compensation", "paper", "-o", str(out)]) == 2
    assert "--compensation needs --motion" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("time,lForarm.rz\n0,1\n")
    assert main(["convert", str(FIGURE), "--motion", str(bad), "-o", str(out)]) == 2
    assert "did you mean 'lForeArm'" in capsys.readouterr().err and not out.exists()


def test_every_bundled_motion_on_the_phf_figure(shared_assets, tmp_path, capsys):
    for name in ("wave", "rub-eyes", "walk-in-place"):
        out = tmp_path / f"{name}.glb"
        assert main(["convert", str(shared_assets / "poser" / "PHF-LoRes.cr2"), "--motion",
                     str(FIXTURES / "motions" / f"{name}.json"), "-o", str(out), "--json"]) == 0
        drift = json.loads(capsys.readouterr().out)["drift"]
        assert drift["after"]["foot_skate_m"] < 1e-6
    assert_valid(*(tmp_path / f"{n}.glb" for n in ("wave", "rub-eyes", "walk-in-place")))


def test_bvh_motion_is_retargeted_onto_the_figure(shared_assets, tmp_path, capsys):
    out = tmp_path / "walk.glb"
    assert main(["convert", str(FIGURE), "--motion", str(shared_assets / "bvh" / "walk.bvh"), "-o", str(out),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["drift"]["retarget"]["matched"] == 29
    assert summary["animations"][0]["fps"] == 25 and summary["animations"][0]["frames"] == 72
    assert summary["drift"]["after"]["foot_skate_m"] <= 0.2 * summary["drift"]["before"]["foot_skate_m"]
    assert_valid(out)


def test_walk_bvh_on_phf_keeps_the_supporting_foot_planted(shared_assets, tmp_path, capsys):
    """walk.bvh (CMU) on PHF with foot-lock: skate and float of the supporting foot under 1 cm, no root jump over 2 cm."""
    figure = shared_assets / "poser" / "PHF-LoRes.cr2"
    clips = {}
    for method in ("none", "foot-lock"):
        out = tmp_path / f"{method}.glb"
        assert main(["convert", str(figure), "--motion", str(shared_assets / "bvh" / "walk.bvh"), "--compensation",
                     method, "-o", str(out), "--json"]) == 0
        summary = json.loads(capsys.readouterr().out)
        clips[method] = io.read(out)
    drift = summary["drift"]
    assert drift["mapping"]["warnings"] == [] and drift["retarget"]["matched"] == 29
    assert drift["root_height"] == "motion's own"
    after = drift["after"]
    assert after["foot_skate_m"] < 0.01 and after["vertical_skate_m"] < 0.01 and after["float_m"] < 0.01
    assert after["penetration_m"] < 0.01 and after["contact_frames"] >= 0.9 * after["frames"]
    assert drift["before"]["float_m"] > 0.02  # CMU's floor is not the figure's
    skel = clips["none"].skeleton
    hip = skel.index("hip")
    offsets = clips["foot-lock"].animations[0].translations[:, hip] - clips["none"].animations[0].translations[:, hip]
    jumps = np.linalg.norm(np.diff(offsets, axis=0), axis=1)
    assert jumps[1:].max() < 0.02  # frame 0 of the CMU file is a T-pose reference frame


def test_clip_picks_the_clip_to_bind_and_to_bake(figure, tmp_path):
    """--clip without --motion: convert binds that clip first (UsdSkel), bake-points bakes it; errors list clips."""
    from dataclasses import replace

    from pxr import Usd, UsdSkel

    from toolkit import io
    from toolkit.cli import main
    from toolkit.creation import wave_motion

    source = tmp_path / "two.glb"
    io.write(replace(figure, animations=(figure.animations[0], wave_motion(seconds=0.4, name="short"))), source)
    out = tmp_path / "two.usda"
    assert main(["convert", str(source), "-o", str(out), "--clip", "short"]) == 0
    stage = Usd.Stage.Open(str(out))
    skel = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    bound = UsdSkel.BindingAPI(skel).GetAnimationSourceRel().GetTargets()[0]
    assert stage.GetPrimAtPath(bound).GetCustomDataByKey("toolkit:name") == "short"
    assert [c.name for c in io.read(out).animations] == ["short", figure.animations[0].name]
    cache = tmp_path / "short.npz"
    assert main(["bake-points", str(source), "-o", str(cache), "--clip", "1"]) == 0
    import numpy as np

    assert np.load(cache)["times"].size == 11  # 0.4 s at 25 fps
    assert main(["convert", str(source), "-o", str(tmp_path / "x.usda"), "--clip", "nope"]) == 2


def test_a_motion_onto_a_file_of_several_figures_needs_figure(figure, tmp_path, capsys):
    from rigs import two_figure_asset

    from toolkit import io
    from toolkit.cli import main

    source = tmp_path / "two.glb"
    io.write(two_figure_asset(figure), source)
    wave = str(FIXTURES / "motions" / "wave.csv")
    assert main(["convert", str(source), "--motion", wave, "-o", str(tmp_path / "x.glb")]) == 2
    err = capsys.readouterr().err
    assert "2 figures" in err and "--figure" in err and "0: BODY" in err and "1: BODY_b" in err
    out = tmp_path / "second.glb"
    assert main(["convert", str(source), "--figure", "BODY_b", "--motion", wave, "-o", str(out)]) == 0
    moved = io.read(out)
    assert len(moved.skeleton.roots()) == 1 and moved.skeleton.joint_count == figure.skeleton.joint_count
    assert moved.meshes[0].points[:, 0].mean() > 0.5  # the copy standing 1 m to the side
    assert main(["convert", str(source), "--figure", "7", "-o", str(tmp_path / "y.glb")]) == 2


def _without_lower_legs(tmp_path):
    """The bundled figure's skeleton without shins, feet and toes (an upper body), written as a BVH."""
    from dataclasses import replace

    from toolkit.model import Asset, Skeleton

    skeleton = io.read(FIGURE).skeleton
    keep = [j for j, n in enumerate(skeleton.names) if not n[1:] in ("Shin", "Foot", "Toe")]
    new_index = {old: k for k, old in enumerate(keep)}
    upper = Skeleton(names=tuple(skeleton.names[j] for j in keep),
                     parents=np.array([new_index.get(int(skeleton.parents[j]), -1) for j in keep]),
                     rest_local=skeleton.rest_local[keep])
    assert "lThigh" in upper.names and "lFoot" not in upper.names and "hip" in upper.names
    path = tmp_path / "upper.bvh"
    io.write(replace(Asset(skeleton=upper), metadata={"name": "upper"}), path)
    return path


def test_a_figure_without_feet_takes_a_motion_uncompensated(tmp_path, capsys):
    """Compensation and the drift report need the canonical hip and feet; without feet the motion still goes on."""
    upper, out = _without_lower_legs(tmp_path), tmp_path / "waving.glb"
    assert main(["convert", str(upper), "--motion", str(WAVE), "-o", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["drift"]["compensation"] == "none"
    assert summary["drift"]["drift"] == "not measured: the figure has no lFoot, rFoot"
    assert io.read(out).animations[0].frame_count == 201
    assert_valid(out)
    assert main(["convert", str(upper), "--motion", str(WAVE), "--compensation", "none", "-o", str(out)]) == 0
    capsys.readouterr()
    assert main(["convert", str(upper), "--motion", str(WAVE), "--compensation", "foot-lock", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--compensation foot-lock needs the canonical joints lFoot, rFoot" in err and "--compensation none" in err
    assert main(["bake-points", str(upper), "--motion", str(WAVE), "-o", str(tmp_path / "p.npz")]) == 0
