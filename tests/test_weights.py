import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rigs import random_skin
from toolkit.errors import ValidationError
from toolkit.model import Skin
from toolkit.ops.weights import compact_influences, float32_unit_rows


def test_merges_duplicates_sorts_and_pads():
    skin = Skin(joint_indices=[[3, 1, 3, 0]], weights=[[0.2, 0.5, 0.1, 0.2]])
    out = compact_influences(skin, max_influences=4)
    assert out.joint_indices.tolist() == [[1, 3, 0, 0]]
    assert np.allclose(out.weights, [[0.5, 0.3, 0.2, 0.0]])


def test_limit_keeps_largest_and_renormalizes():
    skin = Skin(joint_indices=[[0, 1, 2, 3, 4]], weights=[[0.1, 0.4, 0.2, 0.25, 0.05]])
    out = compact_influences(skin, max_influences=2)
    assert out.joint_indices.tolist() == [[1, 3]]
    assert np.allclose(out.weights, [[0.4 / 0.65, 0.25 / 0.65]])


def test_vertex_without_weight_is_an_error_naming_it():
    skin = Skin(joint_indices=[[0], [1]], weights=[[1.0], [0.0]])
    with pytest.raises(ValidationError, match=r"vertices \[1\]"):
        compact_influences(skin)


@pytest.mark.parametrize("bad", [np.nan, np.inf, 1e308])   # 1e308 twice overflows the row's sum
def test_weights_that_are_not_finite_are_an_error_naming_the_vertex(bad):
    skin = Skin(joint_indices=[[0, 1], [1, 2], [0, 2]], weights=[[0.5, 0.5], [0.5, 0.5], [bad, 1e308]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")                    # an error, not a numpy warning and NaN weights
        with pytest.raises(ValidationError, match=r"vertices \[2\].*not finite"):
            compact_influences(skin)


@given(seed=st.integers(0, 2**31), k=st.integers(1, 8))
def test_compacted_rows_sum_to_one_and_are_sorted(seed, k):
    rng = np.random.default_rng(seed)
    skin = random_skin(rng, 40, 12, 6)
    out = compact_influences(skin, max_influences=k)
    assert out.influences == k
    assert np.allclose(out.weights.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(np.diff(out.weights, axis=1) <= 0)


@given(seed=st.integers(0, 2**31))
def test_float32_rows_sum_to_one_in_double(seed):
    rng = np.random.default_rng(seed)
    w = rng.random((200, 8)) ** 3
    w = -np.sort(-w / w.sum(axis=1, keepdims=True), axis=1)
    w32 = float32_unit_rows(w)
    assert w32.dtype == np.float32
    assert np.max(np.abs(w32.astype(np.float64).sum(axis=1) - 1)) <= 2 ** -24
