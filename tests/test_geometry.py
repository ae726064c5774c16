import numpy as np
import pytest

from toolkit.errors import ValidationError
from toolkit.ops.geometry import triangulate_polygons, vertex_normals


def test_fan_triangulation_keeps_corner_positions():
    tris, corners, polygon = triangulate_polygons([3, 4, 5], np.arange(12) + 100)
    assert tris.shape == (1 + 2 + 3, 3)
    assert tris[1].tolist() == [103, 104, 105] and tris[2].tolist() == [103, 105, 106]
    assert polygon.tolist() == [0, 1, 1, 2, 2, 2]
    assert np.array_equal(tris, (np.arange(12) + 100)[corners])


def test_bad_polygons_are_reported():
    with pytest.raises(ValidationError, match=r"polygons \[1\]"):
        triangulate_polygons([3, 2], np.arange(5))
    with pytest.raises(ValidationError, match="add up to 6 corners but 5"):
        triangulate_polygons([3, 3], np.arange(5))


def test_vertex_normals_of_a_ccw_square_point_up():
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [5, 5, 5]], float)
    n = vertex_normals(pts, np.array([[0, 1, 2], [0, 2, 3]]))
    assert np.allclose(n[:4], [0, 0, 1]) and np.allclose(n[4], [0, 1, 0])
