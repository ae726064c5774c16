"""The detector choice (``--detector``): BlazePose heavy on real frames, its model's installation from the npm
package's tarball (checked against its SHA-256, written atomically), and the one-line errors without it."""
import io
import json
import tarfile

import numpy as np
import pytest

from conftest import FIXTURES
from toolkit.capture import detectors
from toolkit.capture.calibration import read_calibration
from toolkit.capture.detectors import DETECTORS, install_model, model_bytes, model_folder
from toolkit.capture.mirror import fix_mirrored_views
from toolkit.capture.triangulate import triangulate_views
from toolkit.cli import main
from toolkit.errors import MissingDependencyError, ReadError, UsageError
from toolkit.model.keypoints import LAYOUTS

CLIP = FIXTURES / "video" / "pose2sim-demo"
HEAVY = DETECTORS["blazepose-heavy"]


def installed_heavy_model() -> bytes:
    folder = model_folder()
    path = None if folder is None else folder / HEAVY.model
    if path is None or not path.is_file():
        pytest.skip(f"BlazePose heavy is not installed ({detectors.install_hint('blazepose-heavy')}; make test does)")
    return path.read_bytes()


def package_tarball(path, members: dict) -> None:
    """A .tgz laid out like an npm package's: {name inside the tarball: bytes}."""
    with tarfile.open(path, "w:gz") as archive:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            archive.addfile(info, io.BytesIO(data))


@pytest.fixture(scope="module")
def both_detectors():
    from toolkit.capture.detect import detect_videos

    installed_heavy_model()
    paths = [CLIP / f"{c}.mp4" for c in ("cam01", "cam02", "cam04")]
    return {name: detect_videos(paths, detector=name) for name in ("blazepose-full", "blazepose-heavy")}


def test_the_heavy_model_installed_is_the_one_of_the_npm_package():
    import hashlib

    assert hashlib.sha256(installed_heavy_model()).hexdigest() == HEAVY.sha256


def test_heavy_on_a_real_clip_agrees_better_between_views(both_detectors):
    """Heavy finds the same person as full (a few pixels apart on the views full does not mirror), mirrors none
    of the views (full mirrors cam02 from the clip's frame 5 on), and its three views agree better."""
    from toolkit.capture.detect import to_layout

    cams = read_calibration(CLIP / "calibration.json")
    cam_list = [cams[c] for c in ("cam01", "cam02", "cam04")]
    full, heavy = both_detectors["blazepose-full"], both_detectors["blazepose-heavy"]
    assert all(d.detector == "blazepose-heavy" and d.found.all() and d.keypoints.shape == (16, 33, 3) for d in heavy)
    assert all(d.detector == "blazepose-full" for d in full)
    for k in (0, 2):
        apart = np.linalg.norm(full[k].keypoints[..., :2] - heavy[k].keypoints[..., :2], axis=-1)
        assert 0.5 < np.median(apart) < 8                   # another model on the same person (half-size frames)
    errors = {}
    for name, found in both_detectors.items():
        fixed, swapped = fix_mirrored_views(cam_list, [to_layout(d.keypoints) for d in found], "body25")
        if name == "blazepose-heavy":
            assert swapped.sum() == 0
        else:
            assert swapped[5:, 1].all()
        errors[name] = np.nanmedian(triangulate_views(cam_list, fixed, LAYOUTS["body25"]).error)
    assert errors["blazepose-heavy"] < errors["blazepose-full"] < 5


def test_track_with_the_heavy_detector_says_so(tmp_path, capsys):
    installed_heavy_model()
    assert main(["track", "--view", str(CLIP / "cam01.mp4"), "--view", str(CLIP / "cam04.mp4"), "--calibration",
                 str(CLIP / "calibration.json"), "--detector", "blazepose-heavy", "--triangulation", "dlt",
                 "-o", str(tmp_path / "t.csv"), "--report", str(tmp_path / "r.json")]) == 0
    report = json.loads((tmp_path / "r.json").read_text())
    assert [v["detector"] for v in report["per_view"]] == [HEAVY.label] * 2
    assert report["reprojection_px"]["median"] < 4


def test_auto_takes_heavy_only_to_refine_a_calibration(tmp_path, monkeypatch):
    """``--detector auto`` (track's default): heavy for --refine-calibration when its model is there, full
    otherwise; without the model a refinement runs full and says so. A name given is taken as it is."""
    from toolkit.capture.detectors import resolve_detector

    folder = tmp_path / "pose_landmark"
    folder.mkdir()
    monkeypatch.setattr(detectors, "model_folder", lambda: folder)
    assert resolve_detector("auto", refine_calibration=False) == ("blazepose-full", None)
    chosen, note = resolve_detector("auto", refine_calibration=True)
    assert chosen == "blazepose-full" and "python -m toolkit.capture.detectors install blazepose-heavy" in note
    (folder / HEAVY.model).write_bytes(b"model")
    assert resolve_detector("auto", refine_calibration=True) == ("blazepose-heavy", None)
    assert resolve_detector("auto", refine_calibration=False) == ("blazepose-full", None)
    assert resolve_detector("blazepose-full", refine_calibration=True) == ("blazepose-full", None)
    monkeypatch.setattr(detectors, "model_folder", lambda: None)               # no mediapipe at all
    assert resolve_detector("auto", refine_calibration=True)[0] == "blazepose-full"
    with pytest.raises(UsageError, match="unknown detector"):
        resolve_detector("openpose", refine_calibration=False)


def test_refining_without_the_heavy_model_runs_full_and_says_so(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(detectors, "model_folder", lambda: tmp_path / "empty")
    assert main(["track", "--view", str(CLIP / "cam01.mp4"), "--view", str(CLIP / "cam04.mp4"), "--calibration",
                 str(CLIP / "calibration.json"), "--refine-calibration", "--triangulation", "dlt",
                 "-o", str(tmp_path / "t.csv"), "--report", str(tmp_path / "r.json")]) == 0
    report = json.loads((tmp_path / "r.json").read_text())
    assert [v["detector"] for v in report["per_view"]] == [DETECTORS["blazepose-full"].label] * 2
    assert report["video_fps"] == 30                  # two views of the 60 fps clip: detected at 30 fps
    assert any("blazepose-heavy" in n and "not installed" in n for n in report["notes"])
    assert "note: --refine-calibration ran blazepose-full" in capsys.readouterr().out


def test_refining_takes_the_heavy_detector_by_default(tmp_path):
    installed_heavy_model()
    assert main(["track", "--view", str(CLIP / "cam01.mp4"), "--view", str(CLIP / "cam04.mp4"), "--calibration",
                 str(CLIP / "calibration.json"), "--refine-calibration", "--triangulation", "dlt",
                 "-o", str(tmp_path / "t.csv"), "--report", str(tmp_path / "r.json")]) == 0
    report = json.loads((tmp_path / "r.json").read_text())
    assert [v["detector"] for v in report["per_view"]] == [HEAVY.label] * 2
    assert not any("not installed" in n for n in report.get("notes", []))


@pytest.mark.parametrize("command", ["detect", "track"])
def test_without_its_model_the_heavy_detector_says_how_to_install_it(tmp_path, capsys, monkeypatch, command):
    monkeypatch.setattr(detectors, "model_folder", lambda: tmp_path / "empty")     # a mediapipe without it
    out = tmp_path / "out"
    args = (["detect", str(CLIP / "cam01.mp4"), "-o", str(out)] if command == "detect" else
            ["track", "--view", str(CLIP / "cam01.mp4"), "--view", str(CLIP / "cam04.mp4"), "--calibration",
             str(CLIP / "calibration.json"), "-o", str(out / "t.csv")])
    assert main([*args, "--detector", "blazepose-heavy"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "python -m toolkit.capture.detectors install blazepose-heavy" in err
    assert "@mediapipe/pose@0.5.1675469404" in err and not out.exists()


def test_installing_from_the_package_tarball(tmp_path):
    data = installed_heavy_model()
    tarball = tmp_path / "mediapipe-pose.tgz"
    package_tarball(tarball, {"package/package.json": b"{}", HEAVY.member: data})
    (tmp_path / "models").mkdir()
    written = install_model("blazepose-heavy", tarball, folder=tmp_path / "models")
    assert written == tmp_path / "models" / HEAVY.model and written.read_bytes() == data
    assert sorted(p.name for p in written.parent.iterdir()) == [HEAVY.model]      # no temporary file left


@pytest.mark.parametrize("members, message", [
    ({"package/pose_landmark_heavy.tflite": b"not the model"}, "SHA-256"),
    ({"package/pose_landmark_full.tflite": b"x"}, "has no package/pose_landmark_heavy.tflite"),
])
def test_a_wrong_package_installs_nothing(tmp_path, members, message):
    tarball = tmp_path / "p.tgz"
    package_tarball(tarball, members)
    (tmp_path / "models").mkdir()
    with pytest.raises(ReadError, match=message):
        install_model("blazepose-heavy", tarball, folder=tmp_path / "models")
    assert not any((tmp_path / "models").iterdir())


def test_a_member_larger_than_any_model_is_refused_before_it_is_read(tmp_path, monkeypatch):
    monkeypatch.setattr(detectors, "MAX_MODEL_BYTES", 64)
    tarball = tmp_path / "p.tgz"
    package_tarball(tarball, {HEAVY.member: bytes(65)})
    with pytest.raises(ReadError, match="65 bytes, more than the 64 a model may have"):
        model_bytes(tarball)
    package_tarball(tarball, {HEAVY.member: bytes(64)})
    with pytest.raises(ReadError, match="SHA-256"):               # within the bound: read, then refused
        model_bytes(tarball)


def test_install_errors(tmp_path, capsys):
    (tmp_path / "p.tgz").write_bytes(b"not a tarball")
    with pytest.raises(ReadError, match="cannot read the package tarball"):
        model_bytes(tmp_path / "p.tgz")
    assert detectors.main(["install", "blazepose-heavy", "--from", str(tmp_path / "p.tgz")]) == 2
    assert "cannot read the package tarball" in capsys.readouterr().err
    with pytest.raises(UsageError, match="ships in the mediapipe wheel"):
        model_bytes(tmp_path / "p.tgz", "blazepose-full")
    with pytest.raises(UsageError, match="unknown detector 'openpose'"):
        detectors.detector("openpose")
    with pytest.raises(MissingDependencyError, match="npm is needed"):
        detectors.npm_pack(HEAVY.package, tmp_path, npm="no-such-npm-here")


def test_model_complexity_picks_the_detector_and_rejects_others():
    from toolkit.capture.detect import detect_video

    with pytest.raises(UsageError, match="model_complexity 0 is none of the detectors'"):
        detect_video(CLIP / "cam01.mp4", model_complexity=0)
    assert [d.model_complexity for d in DETECTORS.values()] == [1, 2]
