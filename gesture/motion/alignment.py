"""Rotations that align vectors: the pieces of rest-pose alignment in retargeting.

All functions take and return float64 numpy arrays; directions need not be unit length (each
function normalises what it uses) but must not be zero.
"""

from __future__ import annotations

import numpy as np

OPPOSITE_COSINE = -1.0 + 1e-9
"""Directions whose cosine is below this are taken as opposite (Rodrigues' formula divides by 1 + cos)."""
PLANE_RANK = 1e-6
"""Vectors span a plane when their second singular value is at least this fraction of the first."""
HELPER_SWITCH = 0.9
"""A helper axis for a perpendicular is X unless the direction is within acos(0.9) of it, then Y."""


def unit(vectors: np.ndarray) -> np.ndarray:
    """`(..., 3)` vectors scaled to unit length (each must be non-zero)."""
    return vectors / np.linalg.norm(vectors, axis=-1, keepdims=True)


def shortest_rotation(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """`(..., 3, 3)`: the smallest rotation taking direction `start` `(..., 3)` onto `end` `(..., 3)`
    (Rodrigues' formula about `start x end`); for opposite directions, a half turn about an axis
    perpendicular to `start`."""
    a, b = unit(np.asarray(start, dtype=np.float64)), unit(np.asarray(end, dtype=np.float64))
    a, b = np.broadcast_arrays(a, b)
    axis = np.cross(a, b)
    cosine = np.sum(a * b, axis=-1)
    opposite = cosine < OPPOSITE_COSINE
    if np.any(opposite):
        helper = np.where(np.abs(a[..., :1]) < HELPER_SWITCH, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        perpendicular = unit(np.cross(a, helper))
        half_turn = 2.0 * perpendicular[..., :, None] * perpendicular[..., None, :] - np.eye(3)
    cross = _cross_matrix(axis)
    factor = 1.0 / (1.0 + np.where(opposite, 0.0, cosine))
    rotation = np.eye(3) + cross + (cross @ cross) * factor[..., None, None]
    return np.where(opposite[..., None, None], half_turn, rotation) if np.any(opposite) else rotation


def best_rotation(start: np.ndarray, end: np.ndarray) -> np.ndarray | None:
    """`(3, 3)`: the rotation R minimising the sum of |R a_i - b_i|^2 over unit `start` rows a_i and
    unit `end` rows b_i (both `(n, 3)`; Kabsch's SVD solution), or None when the rows span less than a
    plane (the rotation about their common line is then not determined)."""
    a, b = unit(np.asarray(start, dtype=np.float64)), unit(np.asarray(end, dtype=np.float64))
    u, singular, vt = np.linalg.svd(a.T @ b)
    if singular[1] < PLANE_RANK * singular[0]:
        return None
    sign = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    return vt.T @ np.diag([1.0, 1.0, sign]) @ u.T


def _cross_matrix(vectors: np.ndarray) -> np.ndarray:
    """`(..., 3, 3)`: the matrices [v]x with [v]x w = v x w."""
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    zero = np.zeros_like(x)
    return np.stack(
        [np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], -2
    )
