import numpy as np
import pytest

from toolkit.errors import ValidationError
from toolkit.model import Animation, Asset, Mesh, Skeleton, Skin


def chain(n=3):
    local = np.tile(np.eye(4), (n, 1, 1))
    local[1:, 1, 3] = 1.0
    return Skeleton(names=[f"j{i}" for i in range(n)], parents=np.arange(-1, n - 1), rest_local=local)


def test_skeleton_arrays_are_read_only_and_bind_defaults_to_rest():
    s = chain()
    with pytest.raises(ValueError):
        s.rest_local[0, 0, 0] = 2.0
    assert np.allclose(s.bind_world[:, 1, 3], [0, 1, 2])
    assert s.paths() == ["j0", "j0/j1", "j0/j1/j2"]
    assert s.children(0) == [1] and s.roots() == [0]


def test_skeleton_rejects_parent_after_child():
    with pytest.raises(ValidationError, match=r"joint 1 'b'.*parents-first"):
        Skeleton(names=["a", "b"], parents=[-1, 1], rest_local=np.tile(np.eye(4), (2, 1, 1)))


def test_skeleton_rejects_duplicate_names():
    with pytest.raises(ValidationError, match="duplicate joint name 'a'"):
        Skeleton(names=["a", "a"], parents=[-1, 0], rest_local=np.tile(np.eye(4), (2, 1, 1)))


def test_mesh_checks_face_indices():
    with pytest.raises(ValidationError, match=r"mesh 'm'.*faces \[0\].*outside 0..2"):
        Mesh(name="m", points=np.zeros((3, 3)), faces=[[0, 1, 3]])


def test_mesh_rejects_nan_points():
    pts = np.zeros((3, 3))
    pts[1, 2] = np.nan
    with pytest.raises(ValidationError, match=r"vertices \[1\]"):
        Mesh(name="m", points=pts, faces=[[0, 1, 2]])


def test_vertex_groups_take_first_face():
    m = Mesh(name="m", points=np.zeros((4, 3)), faces=[[0, 1, 2], [1, 2, 3]], face_groups=[0, 1],
             group_names=("a", "b"))
    assert m.vertex_groups().tolist() == [0, 0, 0, 1]


def test_skin_shape_mismatch():
    with pytest.raises(ValidationError, match="differs"):
        Skin(joint_indices=np.zeros((3, 2), int), weights=np.zeros((3, 1)))


def test_animation_rejects_non_increasing_times():
    with pytest.raises(ValidationError, match=r"sample 2 at 0.04 s follows 0.04 s"):
        Animation(name="a", fps=25, times=[0, 0.04, 0.04], rotations=np.tile([0, 0, 0, 1.0], (3, 1, 1)),
                  translations=np.zeros((3, 1, 3)))


def test_animation_rest_holds_rest_pose():
    s = chain()
    a = Animation.rest(s, times=np.array([0.0, 1.0]))
    assert a.frame_count == 2 and np.allclose(a.translations[1, :, 1], [0, 1, 1])


def test_asset_checks_skin_against_mesh_and_skeleton():
    s = chain()
    mesh = Mesh(name="m", points=np.zeros((3, 3)), faces=[[0, 1, 2]])
    with pytest.raises(ValidationError, match="skin has 2 vertices, mesh has 3"):
        Asset(skeleton=s, meshes=(mesh,), skins=(Skin(np.zeros((2, 1), int), np.ones((2, 1))),))
    with pytest.raises(ValidationError, match=r"outside 0..2"):
        Asset(skeleton=s, meshes=(mesh,), skins=(Skin(np.full((3, 1), 5), np.ones((3, 1))),))
    asset = Asset(skeleton=s, meshes=(mesh,))
    assert asset.skins == (None,)


def test_resource_limits_are_enforced_and_overridable(monkeypatch):
    monkeypatch.setenv("TOOLKIT_MAX_VERTICES", "2")
    with pytest.raises(ValidationError, match="3 vertices is more than the limit of 2.*TOOLKIT_MAX_VERTICES"):
        Mesh(name="m", points=np.zeros((3, 3)), faces=[[0, 1, 2]])
    monkeypatch.setenv("TOOLKIT_MAX_JOINTS", "2")
    with pytest.raises(ValidationError, match="TOOLKIT_MAX_JOINTS"):
        chain(3)
    monkeypatch.setenv("TOOLKIT_MAX_FRAMES", "1")
    with pytest.raises(ValidationError, match="TOOLKIT_MAX_FRAMES"):
        Animation(name="a", fps=25, times=[0, 1], rotations=np.tile([0, 0, 0, 1.0], (2, 1, 1)),
                  translations=np.zeros((2, 1, 3)))
    monkeypatch.delenv("TOOLKIT_MAX_VERTICES")
    Mesh(name="m", points=np.zeros((3, 3)), faces=[[0, 1, 2]])


def test_skeleton_rejects_a_rest_pose_that_overflows_in_world_space():
    import warnings

    rest = np.tile(np.eye(4), (3, 1, 1))
    rest[:, 0, 0] = 1e200  # finite, but the product of two overflows
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValidationError, match=r"joint 1 'b': the rest pose overflows"):
            Skeleton(names=["a", "b", "c"], parents=[-1, 0, 1], rest_local=rest)
    rest[2, 1, 3] = np.nan
    with pytest.raises(ValidationError, match=r"joint 2 'c': rest_local contains NaN"):
        Skeleton(names=["a", "b", "c"], parents=[-1, 0, 1], rest_local=rest)
