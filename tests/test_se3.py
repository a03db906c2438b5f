"""SE(3) helpers: interpolation is linear in translation and geodesic in rotation."""

import numpy as np

from pvp.se3 import PoseInterpolator, angle_between, make_pose, rotvec_to_matrix


def test_interpolation_hits_both_ends_and_halves_the_rotation():
    a = make_pose([0.1, -0.2, 0.3], rotvec_to_matrix([0.1, 0.2, 0.3]))
    b = make_pose([0.5, 0.4, -0.1], rotvec_to_matrix([-0.5, 0.1, 1.0]))
    between = PoseInterpolator(a, b)
    np.testing.assert_allclose(between(0.0), a, atol=1e-12)
    np.testing.assert_allclose(between(1.0), b, atol=1e-12)
    mid = between(0.5)
    np.testing.assert_allclose(mid[:3, 3], (a[:3, 3] + b[:3, 3]) / 2, atol=1e-12)
    total = angle_between(a[:3, :3], b[:3, :3])
    assert abs(angle_between(a[:3, :3], mid[:3, :3]) - total / 2) < 1e-9
    assert abs(angle_between(mid[:3, :3], b[:3, :3]) - total / 2) < 1e-9


def test_interpolation_is_geodesic_at_every_fraction_and_for_equal_ends():
    rng = np.random.default_rng(3)
    for k in range(40):
        a = make_pose(rng.normal(size=3), rotvec_to_matrix(rng.normal(size=3)))
        turn = rng.normal(size=3) * (2.0 if k % 2 else 1e-6)  # large turns and ~equal ends
        b = make_pose(rng.normal(size=3), a[:3, :3] @ rotvec_to_matrix(turn))
        between = PoseInterpolator(a, b)
        total = angle_between(a[:3, :3], b[:3, :3])
        for s in (0.0, 0.25, 0.6, 1.0):
            pose = between(s)
            pos, quat = between.pos_quat(s)
            np.testing.assert_allclose(pose[:3, 3], pos, atol=1e-12)
            assert abs(np.linalg.norm(quat) - 1.0) < 1e-12
            assert abs(angle_between(a[:3, :3], pose[:3, :3]) - s * total) < 1e-7
            np.testing.assert_allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3), atol=1e-12)
        # A whole motion at once gives exactly the targets of one call per step (a replay
        # from a stored state must follow the same targets, bit for bit).
        fractions = np.linspace(0.0, 1.0, 7) ** 2
        positions, quats = between.pos_quats(fractions)
        for s, pos, quat in zip(fractions, positions, quats, strict=True):
            one_pos, one_quat = between.pos_quat(float(s))
            np.testing.assert_array_equal(pos, one_pos)
            np.testing.assert_array_equal(quat, one_quat)
