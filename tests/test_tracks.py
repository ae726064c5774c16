import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from conftest import FIXTURES
from toolkit.errors import ReadError, ValidationError
from toolkit.io.tracks import csv_text, json_text, read_csv, read_json, read_tracks, write_tracks
from toolkit.model.tracks import EulerTracks

COLUMNS = ("hip.tx", "hip.ty", "hip.tz", "hip.rx", "hip.ry", "hip.rz", "lForeArm.rz", "rShldr.rx")


@st.composite
def tracks(draw):
    n = draw(st.integers(1, 12))
    steps = draw(arrays(np.float64, (n,), elements=st.floats(1e-3, 2.0)))
    times = np.cumsum(steps) - steps[0]
    values = draw(arrays(np.float64, (n, len(COLUMNS)), elements=st.floats(-720, 720, allow_subnormal=False)))
    fps = draw(st.sampled_from([24.0, 25.0, 29.97, 30.0]))
    order = draw(st.sampled_from(["ZYX", "XYZ", "YXZ"]))
    return EulerTracks(times=times, columns=COLUMNS, values=values, fps=fps, order=order)


@given(t=tracks())
def test_csv_round_trip_is_exact(t):
    back = read_csv("x.csv", csv_text(t))
    assert np.array_equal(back.times, t.times) and np.array_equal(back.values, t.values)
    assert back.columns == t.columns and back.fps == t.fps and back.order == t.order


@given(t=tracks())
def test_json_round_trip_is_exact(t):
    back = read_json("x.json", json_text(t))
    assert np.array_equal(back.times, t.times) and np.array_equal(back.values, t.values)
    assert back.columns == t.columns and back.fps == t.fps and back.order == t.order


def test_bundled_motions_read_and_agree_between_formats():
    for name in ("wave", "rub-eyes", "walk-in-place"):
        a = read_tracks(FIXTURES / "motions" / f"{name}.csv")
        b = read_tracks(FIXTURES / "motions" / f"{name}.json")
        assert np.array_equal(a.values, b.values) and a.duration == 8.0 and a.fps == 25.0


def test_header_comment_and_units():
    t = read_csv("x.csv", "# order=XYZ fps=30 angles=rad length=cm\ntime,hip.ty,hip.rx\n0,100,3.141592653589793\n")
    assert t.order == "XYZ" and t.fps == 30 and t.values[0].tolist() == pytest.approx([1.0, 180.0])


@pytest.mark.parametrize("text, message", [
    ("time,lForearm.rx\n0,1\n", r"line 1: unknown joint 'lForearm'.*did you mean 'lForeArm'"),
    ("time,hip.rq\n0,1\n", r"line 1: column 'hip.rq' is not 'joint.channel'"),
    ("time,leftEye.rx\n0,1\n", r"joint 'leftEye' is fixed"),
    ("time,lHand.tx\n0,1\n", r"'lHand' has no translation channels"),
    ("time,hip.rx\n0,1\n0.5,2\n0.4,3\n", r"line 4: time 0.4 s does not come after 0.5 s"),
    ("time,hip.rx\n0,nan\n", r"line 2: hip.rx is NaN or infinite"),
    ("time,hip.rx\n0,abc\n", r"line 2: 'abc' is not a number"),
    ("# angles=gradians\ntime,hip.rx\n0,1\n", r"unknown angle unit 'gradians'"),
    ("time,hip.rx,hip.ry\n0,1\n", r"line 2: 2 values for 3 columns"),
])
def test_csv_errors_name_the_line(text, message):
    with pytest.raises(ReadError, match=message):
        read_csv("motion.csv", text)


def test_json_errors():
    with pytest.raises(ReadError, match="not a toolkit track file"):
        read_json("m.json", '{"times": []}')
    with pytest.raises(ReadError, match=r"unknown length unit 'inch'"):
        read_json("m.json", '{"format": "toolkit-tracks", "version": 1, "units": {"length": "inch"}, '
                            '"times": [0], "channels": ["hip.tx"], "values": [[1]]}')


def test_model_rejects_bad_tables():
    with pytest.raises(ValidationError, match="appears twice"):
        EulerTracks(times=[0], columns=("hip.rx", "hip.rx"), values=[[0, 0]])
    with pytest.raises(ValidationError, match="increase strictly"):
        EulerTracks(times=[0, 0], columns=("hip.rx",), values=[[0], [1]])


def test_write_tracks_by_extension(tmp_path):
    t = EulerTracks(times=[0, 1], columns=("hip.rx",), values=[[0], [10]])
    write_tracks(t, tmp_path / "a.csv")
    write_tracks(t, tmp_path / "a.json")
    assert np.array_equal(read_tracks(tmp_path / "a.csv").values, read_tracks(tmp_path / "a.json").values)
