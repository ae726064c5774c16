"""Small random rigs built in code, for tests (import as ``from rigs import ...``)."""
from __future__ import annotations

import numpy as np

from toolkit.model import Skeleton, Skin
from toolkit.transforms import compose_trs


def random_quats(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def random_skeleton(rng: np.random.Generator, joints: int, *, bind_at_rest: bool = False) -> Skeleton:
    """A random parents-first hierarchy with random rest (and, unless told, bind) transforms."""
    parents = np.array([-1] + [int(rng.integers(0, i)) for i in range(1, joints)])
    rest = compose_trs(rng.uniform(-0.5, 0.5, (joints, 3)), random_quats(rng, (joints,)))
    skeleton = Skeleton(names=[f"j{i}" for i in range(joints)], parents=parents, rest_local=rest)
    if bind_at_rest:
        return skeleton
    bind_local = compose_trs(rng.uniform(-0.5, 0.5, (joints, 3)), random_quats(rng, (joints,)))
    bind = Skeleton(names=skeleton.names, parents=parents, rest_local=bind_local).rest_world()
    return Skeleton(names=skeleton.names, parents=parents, rest_local=rest, bind_world=bind)


def random_skin(rng: np.random.Generator, vertices: int, joints: int, influences: int) -> Skin:
    """Random distinct joints per vertex, weights summing to 1."""
    idx = np.argsort(rng.random((vertices, joints)), axis=1)[:, :influences]
    w = rng.random((vertices, influences)) + 1e-3
    return Skin(joint_indices=idx, weights=w / w.sum(axis=1, keepdims=True))
