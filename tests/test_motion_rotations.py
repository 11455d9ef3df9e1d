"""Euler angles and rotation matrices: the intrinsic convention, round trips, SVD projection, continuity."""

from __future__ import annotations

import numpy as np
import pytest

from gesture.motion.rotations import (
    TAIT_BRYAN_ORDERS,
    continuous_euler,
    euler_to_matrix,
    matrix_to_euler,
    nearest_rotation,
)


def _elementary(axis: str, degrees: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation about one axis, written out by hand (column-vector convention)."""
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    one, zero = np.ones_like(c), np.zeros_like(c)
    rows = {
        "X": [[one, zero, zero], [zero, c, -s], [zero, s, c]],
        "Y": [[c, zero, s], [zero, one, zero], [-s, zero, c]],
        "Z": [[c, -s, zero], [s, c, zero], [zero, zero, one]],
    }[axis]
    return np.moveaxis(np.array(rows), -1, 0)


def _random_angles(count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-179.0, 179.0, (count, 3))
    angles[:, 1] = rng.uniform(-89.0, 89.0, count)
    return angles


@pytest.mark.parametrize("order", TAIT_BRYAN_ORDERS)
def test_euler_to_matrix_is_the_intrinsic_product_in_channel_order(order: str) -> None:
    angles = _random_angles(50, 0)
    expected = (
        _elementary(order[0], angles[:, 0])
        @ _elementary(order[1], angles[:, 1])
        @ _elementary(order[2], angles[:, 2])
    )
    np.testing.assert_allclose(euler_to_matrix(angles, order), expected, atol=1e-12)


@pytest.mark.parametrize("order", TAIT_BRYAN_ORDERS)
def test_matrix_to_euler_inverts_euler_to_matrix(order: str) -> None:
    angles = _random_angles(200, 1).reshape(20, 10, 3)
    np.testing.assert_allclose(matrix_to_euler(euler_to_matrix(angles, order), order), angles, atol=1e-9)


@pytest.mark.parametrize("order", TAIT_BRYAN_ORDERS)
def test_the_twin_triple_gives_the_same_rotation(order: str) -> None:
    angles = _random_angles(50, 2)
    twin = np.stack([angles[:, 0] + 180.0, 180.0 - angles[:, 1], angles[:, 2] + 180.0], axis=1)
    np.testing.assert_allclose(euler_to_matrix(twin, order), euler_to_matrix(angles, order), atol=1e-12)


def test_fewer_than_three_axes_and_none() -> None:
    np.testing.assert_allclose(
        euler_to_matrix(np.full((4, 1), 30.0), "Z"), _elementary("Z", np.full(4, 30.0))
    )
    np.testing.assert_array_equal(
        euler_to_matrix(np.zeros((2, 5, 0)), ""), np.broadcast_to(np.eye(3), (2, 5, 3, 3))
    )
    with pytest.raises(ValueError, match="order 'ZX'"):
        euler_to_matrix(np.zeros((3, 3)), "ZX")
    with pytest.raises(ValueError, match="rotation order 'ZZX'"):
        matrix_to_euler(np.eye(3)[None], "ZZX")


def test_nearest_rotation_projects_onto_proper_rotations() -> None:
    rng = np.random.default_rng(3)
    rotations = euler_to_matrix(_random_angles(100, 4), "ZXY")
    np.testing.assert_allclose(nearest_rotation(rotations), rotations, atol=1e-12)
    noisy = rotations + rng.normal(0.0, 0.02, rotations.shape)
    projected = nearest_rotation(noisy)
    np.testing.assert_allclose(
        projected @ np.swapaxes(projected, -1, -2), np.broadcast_to(np.eye(3), (100, 3, 3)), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(projected), 1.0, atol=1e-12)
    # The projection is the closest rotation, so it is at least as close to the noisy input as the truth.
    assert np.all(
        np.linalg.norm(projected - noisy, axis=(1, 2))
        <= np.linalg.norm(rotations - noisy, axis=(1, 2)) + 1e-12
    )
    reflected = nearest_rotation(-rotations)
    np.testing.assert_allclose(np.linalg.det(reflected), 1.0, atol=1e-12)


def test_continuous_euler_follows_a_path_through_180_and_past_gimbal() -> None:
    t = np.linspace(0.0, 1.0, 300)
    # First angle runs -100 -> 240 (crosses +-180), middle one swings to 110 (past +90), third crosses -180.
    path = np.stack([-100.0 + 340.0 * t, 30.0 + 80.0 * np.sin(3.0 * t), -170.0 - 50.0 * t], axis=1)
    decomposed = matrix_to_euler(euler_to_matrix(path, "ZXY"), "ZXY")
    assert np.abs(np.diff(decomposed, axis=0)).max() > 90.0
    np.testing.assert_allclose(continuous_euler(decomposed), path, atol=1e-9)


def test_continuous_euler_keeps_short_and_multi_joint_inputs() -> None:
    one = np.array([[10.0, 20.0, 30.0]])
    np.testing.assert_array_equal(continuous_euler(one), one)
    t = np.linspace(0.0, 1.0, 50)[:, None]
    paths = np.stack(
        [np.hstack([170 + 40 * t, 10 * t, -20 * t]), np.hstack([5 * t, 20 * t, -175 - 30 * t])], axis=1
    )
    decomposed = matrix_to_euler(euler_to_matrix(paths, "XYZ"), "XYZ")
    np.testing.assert_allclose(continuous_euler(decomposed), paths, atol=1e-9)
