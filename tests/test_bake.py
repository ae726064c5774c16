import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from toolkit.canonical import canonical_skeleton
from toolkit.model.tracks import EulerTracks
from toolkit.ops.bake import bake_tracks
from toolkit.ops.fk import animation_from_euler
from toolkit.ops.resample import frame_times, resample, sample_quaternions
from toolkit.transforms import euler_to_quat, quat_slerp


def test_frames_follow_j_equals_round_v_t():
    assert np.allclose(frame_times(0.0, 8.0, 25), np.arange(201) / 25)
    assert frame_times(0.0, 1.0, 30).size == 31


def test_bake_at_keys_equals_eq3_and_between_keys_is_slerp():
    skel = canonical_skeleton()
    t = EulerTracks(times=[0.0, 1.0], columns=("lForeArm.rx", "lForeArm.ry", "lForeArm.rz"),
                    values=[[0, 0, 0], [30, -40, 80]], fps=25)
    clip = bake_tracks(skel, t)
    j = skel.index("lForeArm")
    assert clip.frame_count == 26 and clip.fps == 25
    end = euler_to_quat(np.radians([30, -40, 80]), "ZYX")
    assert abs(abs(np.dot(clip.rotations[-1, j], end)) - 1) < 1e-12
    mid = quat_slerp(np.array([0, 0, 0, 1.0]), end, 0.48)
    assert abs(abs(np.dot(clip.rotations[12, j], mid)) - 1) < 1e-12
    # Joints without tracks stay at rest.
    assert np.allclose(clip.rotations[:, skel.index("rHand")], [0, 0, 0, 1])


def test_bake_equals_animation_from_euler_at_every_frame_key():
    skel = canonical_skeleton()
    times = np.arange(11) / 25
    angles = np.radians(np.random.default_rng(3).uniform(-40, 40, (11, 3)))
    t = EulerTracks(times=times, columns=("chest.rx", "chest.ry", "chest.rz"), values=np.degrees(angles), fps=25)
    full = np.zeros((11, skel.joint_count, 3))
    full[:, skel.index("chest")] = angles
    reference = animation_from_euler(skel, times, full, fps=25)
    baked = bake_tracks(skel, t)
    dots = np.abs(np.sum(baked.rotations * reference.rotations, axis=-1))
    assert np.allclose(dots, 1.0, atol=1e-12)


def test_translation_channels_are_offsets_from_rest():
    skel = canonical_skeleton()
    t = EulerTracks(times=[0, 1], columns=("hip.ty",), values=[[0], [0.1]], fps=25)
    clip = bake_tracks(skel, t)
    assert np.allclose(clip.translations[-1, skel.index("hip")], [0, 1.08, 0])
    assert np.allclose(clip.translations[13, skel.index("hip")], [0, 0.98 + 0.052, 0])


@given(a=st.floats(-170, 170), b=st.floats(-170, 170))
def test_slerp_sampling_is_unit_and_sign_continuous(a, b):
    keys = euler_to_quat(np.radians([[0, 0, a], [0, 0, b]]))
    out = sample_quaternions([0.0, 1.0], keys, np.linspace(0, 1, 9))
    assert np.allclose(np.linalg.norm(out, axis=1), 1.0)
    assert np.all(np.sum(out[1:] * out[:-1], axis=1) >= 0)


def test_resample_keeps_span_and_endpoints(figure):
    clip = figure.animations[0]
    out = resample(clip, 30.0)
    assert out.fps == 30 and out.times[0] == 0 and np.isclose(out.times[-1], clip.times[-1])
    assert np.allclose(np.abs(np.sum(out.rotations[-1] * clip.rotations[-1], axis=-1)), 1.0)
