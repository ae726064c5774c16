import numpy as np

from rigs import random_skin
from toolkit.creation import humanoid
from toolkit.model import Skin
from toolkit.ops.validate import validate_asset, validate_skin


def codes(findings):
    return {f.code: f for f in findings}


def test_clean_skin_has_no_errors(rng):
    found = codes(validate_skin(random_skin(rng, 30, 5, 3), 5))
    assert not [f for f in found.values() if f.severity == "error"]


def test_each_problem_has_its_code_indices_and_count():
    w = np.array([[0.5, 0.5], [0.7, 0.2], [np.nan, 1.0], [-0.2, 1.2], [0.0, 0.0], [0.5, 0.5], [1.0, 0.0]])
    j = np.array([[0, 1], [0, 1], [0, 1], [0, 1], [0, 1], [2, 2], [9, 0]])
    found = codes(validate_skin(Skin(joint_indices=j, weights=w), 4, location="mesh 'm'"))
    assert found["SKIN_WEIGHT_SUM"].indices == (1,)
    assert found["SKIN_WEIGHT_NOT_FINITE"].indices == (2,)
    assert found["SKIN_WEIGHT_NEGATIVE"].indices == (3,)
    assert found["SKIN_NO_INFLUENCE"].indices == (4,)
    assert found["SKIN_DUPLICATE_JOINT"].indices == (5,) and found["SKIN_DUPLICATE_JOINT"].severity == "error"
    assert found["SKIN_JOINT_OUT_OF_RANGE"].indices == (6,)
    assert found["SKIN_UNUSED_JOINT"].indices == (3,)
    assert "mesh 'm'" in str(found["SKIN_WEIGHT_SUM"]) and "error: SKIN_WEIGHT_SUM" in str(found["SKIN_WEIGHT_SUM"])


def test_too_many_influences_lists_first_few_and_count():
    w = np.full((20, 5), 0.2)
    j = np.tile(np.arange(5), (20, 1))
    f = codes(validate_skin(Skin(joint_indices=j, weights=w), 5, max_influences=4))["SKIN_TOO_MANY_INFLUENCES"]
    assert f.indices == (0, 1, 2, 3, 4) and f.count == 20 and "20 in all" in str(f)


def test_humanoid_is_valid_and_every_part_joint_is_used():
    report = validate_asset(humanoid(), max_influences=4)
    assert report.ok
    unused = [f for f in report.findings if f.code == "SKIN_UNUSED_JOINT"]
    assert len(unused) == 1 and unused[0].indices == (0,)  # only BODY drives no vertex
