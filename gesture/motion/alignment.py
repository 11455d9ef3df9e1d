"""Rotations that align vectors: the pieces of rest-pose alignment in retargeting.

All functions take and return float64 numpy arrays; directions need not be unit length (each
function normalises what it uses) but must not be zero.
"""

from __future__ import annotations

import numpy as np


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
    opposite = cosine < -1.0 + 1e-9
    if np.any(opposite):
        helper = np.where(np.abs(a[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        perpendicular = unit(np.cross(a, helper))
        half_turn = 2.0 * perpendicular[..., :, None] * perpendicular[..., None, :] - np.eye(3)
    cross = _cross_matrix(axis)
    factor = 1.0 / (1.0 + np.where(opposite, 0.0, cosine))
    rotation = np.eye(3) + cross + (cross @ cross) * factor[..., None, None]
    return np.where(opposite[..., None, None], half_turn, rotation) if np.any(opposite) else rotation


def axis_rotation(axis: np.ndarray, radians: float) -> np.ndarray:
    """`(3, 3)`: the rotation by `radians` about direction `axis` `(3,)` (right-handed)."""
    cross = _cross_matrix(unit(np.asarray(axis, dtype=np.float64)))
    return np.eye(3) + np.sin(radians) * cross + (1.0 - np.cos(radians)) * (cross @ cross)


def best_rotation(start: np.ndarray, end: np.ndarray) -> np.ndarray | None:
    """`(3, 3)`: the rotation R minimising the sum of |R a_i - b_i|^2 over unit `start` rows a_i and
    unit `end` rows b_i (both `(n, 3)`; Kabsch's SVD solution), or None when the rows span less than a
    plane (the rotation about their common line is then not determined)."""
    a, b = unit(np.asarray(start, dtype=np.float64)), unit(np.asarray(end, dtype=np.float64))
    u, singular, vt = np.linalg.svd(a.T @ b)
    if singular[1] < 1e-6 * max(singular[0], 1e-300):
        return None
    sign = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    return vt.T @ np.diag([1.0, 1.0, sign]) @ u.T


def twist_angle(axis: np.ndarray, start: np.ndarray, end: np.ndarray, min_fraction: float) -> float:
    """Radians to turn about `axis` `(3,)` so that the `start` rows `(n, 3)`, seen perpendicular to the
    axis, best match the `end` rows (least squares, weighted by their perpendicular lengths); 0 when
    no pair has both perpendicular parts above `min_fraction` of their own lengths."""
    axis = unit(np.asarray(axis, dtype=np.float64))
    start, end = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    p = start - np.outer(start @ axis, axis)
    q = end - np.outer(end @ axis, axis)
    usable = (np.linalg.norm(p, axis=1) > min_fraction * np.linalg.norm(start, axis=1)) & (
        np.linalg.norm(q, axis=1) > min_fraction * np.linalg.norm(end, axis=1)
    )
    if not np.any(usable):
        return 0.0
    p, q = unit(p[usable]), unit(q[usable])
    return float(np.arctan2(np.sum(np.cross(p, q) @ axis), np.sum(p * q)))


def _cross_matrix(vectors: np.ndarray) -> np.ndarray:
    """`(..., 3, 3)`: the matrices [v]x with [v]x w = v x w."""
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    zero = np.zeros_like(x)
    return np.stack(
        [np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], -2
    )
