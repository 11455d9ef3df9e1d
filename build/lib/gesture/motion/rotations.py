"""Euler angles <-> rotation matrices, vectorised over any leading shape.

Orders are upper-case axis strings such as "ZXY": intrinsic rotations applied in that order, which
is how BVH channel lists read (`Zrotation Xrotation Yrotation` -> R = Rz @ Rx @ Ry, column vectors).
Angles are in degrees.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.transform import Rotation

from gesture.errors import InputError

TAIT_BRYAN_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")

_AXES = "XYZ"
_Quaternion = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""A quaternion's (x, y, z, w) components, each an array of the same shape."""


def euler_to_matrix(angles: np.ndarray, order: str) -> np.ndarray:
    """`(..., len(order))` degrees -> `(..., 3, 3)` float64 rotation matrices.

    `order` may name 0 to 3 axes (a BVH joint can lack some rotation channels); "" gives identities.
    One vectorised pass over every leading index: each angle becomes a unit quaternion about its axis,
    the quaternions are multiplied in `order` (intrinsic) and the product becomes a matrix. This is
    the arithmetic of scipy's `Rotation.from_euler(order, angles, degrees=True).as_matrix()`, operation
    for operation, so the two agree to the last bit.
    """
    angles = np.asarray(angles, dtype=np.float64)
    if angles.shape[-1:] != (len(order),):
        raise ValueError(f"angles of shape {angles.shape} do not end in {len(order)} (order {order!r})")
    lead = angles.shape[:-1]
    if not order:
        return np.broadcast_to(np.eye(3), (*lead, 3, 3)).copy()
    if (
        len(order) > 3
        or set(order) - set(_AXES)
        or any(a == b for a, b in zip(order[:-1], order[1:], strict=True))
    ):
        raise InputError(f"rotation order {order!r} must name up to 3 of X, Y, Z, no axis twice in a row")
    half_radians = angles * (np.pi / 180.0) / 2.0
    quaternion = _axis_quaternion(order[0], half_radians[..., 0])
    for position in range(1, len(order)):
        quaternion = _quaternion_product(
            quaternion, _axis_quaternion(order[position], half_radians[..., position])
        )
    return _quaternion_matrix(quaternion)


def matrix_to_euler(matrices: np.ndarray, order: str) -> np.ndarray:
    """`(..., 3, 3)` rotation matrices -> `(..., 3)` float64 degrees in `order` (three distinct axes).

    The first and last angles lie in (-180, 180], the middle one in [-90, 90].
    """
    if order not in TAIT_BRYAN_ORDERS:
        raise ValueError(f"rotation order {order!r} is not one of {', '.join(TAIT_BRYAN_ORDERS)}")
    matrices = np.asarray(matrices, dtype=np.float64)
    lead = matrices.shape[:-2]
    with warnings.catch_warnings():
        # At gimbal lock scipy sets the third angle to 0 and warns; the rotation is still exact.
        warnings.filterwarnings("ignore", message="Gimbal lock detected")
        angles = Rotation.from_matrix(matrices.reshape(-1, 3, 3)).as_euler(order, degrees=True)
    return angles.reshape(*lead, 3)


def nearest_rotation(matrices: np.ndarray) -> np.ndarray:
    """`(..., 3, 3)` any matrices -> `(..., 3, 3)` float64: the nearest rotation (Frobenius norm,
    det +1) by SVD, M = U S V^T -> U diag(1, 1, det(U V^T)) V^T."""
    u, _, vt = np.linalg.svd(np.asarray(matrices, dtype=np.float64))
    sign = np.sign(np.linalg.det(u @ vt))
    sign[sign == 0] = 1.0
    u[..., :, 2] *= sign[..., None]
    return u @ vt


def continuous_euler(angles: np.ndarray) -> np.ndarray:
    """`(frames, ..., 3)` Tait-Bryan degrees -> the same rotations as a path without jumps along axis 0.

    Each frame may switch to the equivalent triple (a + 180, 180 - b, c + 180), which removes the
    180-degree flips a decomposition makes when the middle angle passes +-90; then every angle is
    unwrapped against the previous frame, which removes the 360-degree jumps. Frame 0 is kept.
    """
    angles = np.asarray(angles, dtype=np.float64)
    if angles.shape[0] < 2:
        return angles.copy()
    other = angles + np.array([180.0, 0.0, 180.0])
    other[..., 1] = 180.0 - angles[..., 1]
    previous = angles[:-1]
    stay = np.sum(_wrap(angles[1:] - previous) ** 2, axis=-1)
    switch = np.sum(_wrap(other[1:] - previous) ** 2, axis=-1)
    # (a, b, c) and its twin are equally far from a previous twin pair, so whether frame t switches
    # branch relative to frame t-1 does not depend on the branch frame t-1 ended on.
    flips = np.concatenate([np.zeros((1, *stay.shape[1:]), dtype=bool), switch < stay], axis=0)
    branch = (np.cumsum(flips, axis=0) % 2).astype(bool)
    chosen = np.where(branch[..., None], other, angles)
    return np.unwrap(chosen, period=360.0, axis=0)


def _wrap(degrees: np.ndarray) -> np.ndarray:
    """Angles mapped into [-180, 180)."""
    return (degrees + 180.0) % 360.0 - 180.0


def _axis_quaternion(axis: str, half_radians: np.ndarray) -> _Quaternion:
    """The unit quaternions of rotations by `2 * half_radians` about `axis` ("X", "Y" or "Z")."""
    parts = [np.zeros_like(half_radians) for _ in _AXES]
    parts[_AXES.index(axis)] = np.sin(half_radians)
    return parts[0], parts[1], parts[2], np.cos(half_radians)


def _quaternion_product(p: _Quaternion, q: _Quaternion) -> _Quaternion:
    """The Hamilton product p q: the rotation q, then p, in column-vector terms."""
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    cross = (py * qz - pz * qy, pz * qx - px * qz, px * qy - py * qx)
    return (
        pw * qx + qw * px + cross[0],
        pw * qy + qw * py + cross[1],
        pw * qz + qw * pz + cross[2],
        pw * qw - px * qx - py * qy - pz * qz,
    )


def _quaternion_matrix(quaternion: _Quaternion) -> np.ndarray:
    """`(..., 3, 3)` rotation matrices of unit quaternions."""
    x, y, z, w = quaternion
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    matrix = np.empty((*x.shape, 3, 3))
    matrix[..., 0, 0] = x2 - y2 - z2 + w2
    matrix[..., 0, 1] = 2 * (xy - zw)
    matrix[..., 0, 2] = 2 * (xz + yw)
    matrix[..., 1, 0] = 2 * (xy + zw)
    matrix[..., 1, 1] = -x2 + y2 - z2 + w2
    matrix[..., 1, 2] = 2 * (yz - xw)
    matrix[..., 2, 0] = 2 * (xz - yw)
    matrix[..., 2, 1] = 2 * (yz + xw)
    matrix[..., 2, 2] = -x2 - y2 + z2 + w2
    return matrix
