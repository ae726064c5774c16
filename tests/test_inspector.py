"""The inspector: data first (what is rendered), pixels second (what it looks like)."""
from pathlib import Path

import numpy as np
import pytest

from conftest import FIXTURES
from toolkit import io
from toolkit.cli import main
from toolkit.errors import UsageError
from toolkit.inspector import Inspector
from toolkit.model import Asset
from toolkit.ops.fk import animation_from_euler
from toolkit.ops.lbs import skin_asset

IMAGES = Path(__file__).resolve().parent / "images"
SIZE = (240, 270)


@pytest.fixture(scope="module")
def wave():
    return io.read(FIXTURES / "humanoid-wave.glb")


def test_rendered_points_are_the_lbs_output(wave):
    ins = Inspector(wave)
    clip = wave.animations[0]
    frame = 60
    poly = ins.polydata(float(clip.times[frame]))
    assert np.allclose(poly.points, skin_asset(wave)[0][frame], atol=1e-6)  # pyvista stores float32
    between = ins.points(float((clip.times[10] + clip.times[11]) / 2))
    assert not np.allclose(between, skin_asset(wave)[0][10])


def test_weight_colors_are_the_weights(wave):
    ins = Inspector(wave)
    skel, skin = wave.skeleton, wave.skins[0]
    poly = ins.polydata(color="weights", joint="rShldr")
    assert np.allclose(poly.point_data["weights"], skin.dense(skel.joint_count)[:, skel.index("rShldr")])
    assert np.array_equal(ins.polydata(color="influences").point_data["influences"],
                          np.count_nonzero(skin.weights, axis=1))
    assert np.allclose(ins.polydata(color="weight-error").point_data["weight-error"], 0, atol=1e-12)
    assert np.array_equal(ins.polydata(color="groups").cell_data["groups"], wave.meshes[0].face_groups)
    with pytest.raises(UsageError, match="needs --joint"):
        ins.polydata(color="weights")


def figure_mask(img: np.ndarray) -> np.ndarray:
    return np.any(img < 235, axis=-1)  # the background is white


def test_figure_fills_a_sensible_part_of_the_frame(wave):
    img = Inspector(wave).image(window_size=SIZE)
    assert img.shape == (SIZE[1], SIZE[0], 3)
    share = figure_mask(img).mean()
    assert 0.05 < share < 0.6
    rows = np.nonzero(figure_mask(img).any(axis=1))[0]
    assert rows[0] < 0.3 * SIZE[1] and rows[-1] > 0.75 * SIZE[1]  # head near the top, feet near the bottom


def test_raising_the_right_arm_changes_only_that_side(wave):
    skel = wave.skeleton
    angles = np.zeros((2, skel.joint_count, 3))
    angles[1, skel.index("rShldr"), 2] = np.radians(-60)  # the right arm (-X) up at t = 1 s
    clip = animation_from_euler(skel, np.array([0.0, 1.0]), angles, fps=25)
    ins = Inspector(Asset(skeleton=skel, meshes=wave.meshes, skins=wave.skins, animations=(clip,)))
    rest, img = ins.image(0.0, window_size=SIZE), ins.image(1.0, window_size=SIZE)
    changed = np.any(np.abs(img.astype(int) - rest.astype(int)) > 30, axis=-1)
    cols = np.nonzero(changed.any(axis=0))[0]
    # The figure's right is the viewer's left from the front: every change is left of the body's middle.
    assert changed.sum() > 200
    assert cols.max() < SIZE[0] * 0.5
    rows = np.nonzero(changed.any(axis=1))[0]
    assert rows.max() < SIZE[1] * 0.45  # nothing below the chest moved


def _compare(img: np.ndarray, reference: Path) -> float:
    """Mean absolute difference from a committed reference (written once, when it is missing)."""
    import cv2

    if not reference.exists():
        cv2.imwrite(str(reference), img[..., ::-1])
    ref = cv2.imread(str(reference))[..., ::-1]
    assert ref.shape == img.shape
    return float(np.mean(np.abs(ref.astype(float) - img.astype(float))))


@pytest.mark.parametrize("name, options", [
    ("front-skeleton", dict(time=2.0, skeleton=True)),
    ("side-weights", dict(time=0.0, camera="side", color="weights", joint="rForeArm")),
    ("iso-feet", dict(time=4.0, camera="iso", feet=True)),
])
def test_image_regressions(wave, name, options):
    """Warn above 1 grey level of mean difference, fail above 6 (renderers differ slightly)."""
    time = options.pop("time")
    img = Inspector(wave).image(time, window_size=SIZE, **options)
    difference = _compare(img, IMAGES / f"{name}.png")
    if difference > 1.0:
        import warnings
        warnings.warn(f"{name}: mean difference {difference:.2f} from the reference image")
    assert difference < 6.0


def test_contact_sheet_and_movies(wave, tmp_path):
    import cv2

    sheet = Inspector(wave).contact_sheet(tmp_path / "sheet.png", times=[0, 4, 8], tile=(120, 140))
    img = cv2.imread(str(sheet))
    assert img.shape == (2 * 140, 3 * 120, 3)
    gif = Inspector(wave).movie(tmp_path / "m.gif", times=[0, 1, 2], window_size=(96, 108))
    mp4 = Inspector(wave).movie(tmp_path / "m.mp4", times=[0, 1, 2], window_size=(96, 108), turntable=True)
    from PIL import Image
    with Image.open(gif) as image:
        assert image.n_frames == 3
    capture = cv2.VideoCapture(str(mp4))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 3


def test_cli_inspect_writes_files_and_checks_options(tmp_path, capsys):
    glb = str(FIXTURES / "humanoid-wave.glb")
    shot = tmp_path / "s.png"
    assert main(["inspect", glb, "--time", "1.5", "--color", "influences", "--screenshot", str(shot),
                 "--window-size", "160x180"]) == 0
    assert shot.is_file() and f"wrote {shot}" in capsys.readouterr().out
    sheet = tmp_path / "sheet.png"
    assert main(["inspect", glb, "--frames", "0:201:100", "--contact-sheet", str(sheet)]) == 0
    assert sheet.is_file()
    assert main(["inspect", glb, "--color", "weights", "--screenshot", str(tmp_path / "x.png")]) == 2
    assert "needs --joint" in capsys.readouterr().err
    assert main(["inspect", glb, "--window-size", "big", "--screenshot", str(tmp_path / "y.png")]) == 2
    assert main(["inspect", glb, "--frames", "500:600", "--contact-sheet", str(tmp_path / "z.png")]) == 2


def test_interactive_slider_and_joint_picker_callbacks(wave):
    import toolkit

    ins = Inspector(toolkit.read(FIXTURES / "humanoid-wave.glb"))
    plotter, set_time, pick = ins.interactive(off_screen=True, window_size=(200, 220))
    try:
        set_time(2.0)
        assert np.allclose(plotter.actors["mesh0"].mapper.dataset.points, ins.points(2.0), atol=1e-6)
        hand = ins.joint_world(2.0)[wave.skeleton.index("rHand"), :3, 3]
        assert pick(hand + 0.001) == "rHand"
        weights = plotter.actors["mesh0"].mapper.dataset.point_data["weights"]
        assert np.allclose(weights, wave.skins[0].dense(wave.skeleton.joint_count)[:, wave.skeleton.index("rHand")])
        assert len(plotter.widgets.slider_widgets) == 1
    finally:
        plotter.close()


def test_without_a_time_the_clip_start_is_shown_not_the_rest_pose():
    """``inspect --motion X --screenshot`` (no --time) rendered the figure's rest pose: a LaFAN1 or
    Bandai-Namco clip on PHF looked like a T-pose. ``plot``'s documented default is the clip's start."""
    from dataclasses import replace

    rest = io.read(FIXTURES / "humanoid-wave.glb")
    clip = rest.animations[0]
    start = float(clip.times[60])  # a clip that starts with the arm raised
    raised = replace(rest, animations=(replace(clip, times=clip.times[60:] - clip.times[60] + start,
                                               rotations=clip.rotations[60:], translations=clip.translations[60:],
                                               scales=clip.scales[60:],
                                               blend_shape_weights=clip.blend_shape_weights[60:]),))
    ins = Inspector(raised)
    default = ins.image(window_size=SIZE)
    assert np.array_equal(default, ins.image(start, window_size=SIZE))
    shown_rest = Inspector(replace(raised, animations=())).image(window_size=SIZE)
    assert not np.array_equal(default, shown_rest)
