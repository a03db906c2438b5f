"""Rigid transforms in SE(3), as 4x4 homogeneous matrices (float64).

Quaternions follow MuJoCo's order (w, x, y, z). Rotation vectors are axis * angle (radians).
Everything here is plain numpy so the reversal algebra can be tested to 1e-12.
"""

from __future__ import annotations

import math

import numpy as np

_EPS = 1e-12


def skew(v: np.ndarray) -> np.ndarray:
    """The 3x3 cross-product matrix of ``v``."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotvec_to_matrix(rv: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: rotation vector (3,) -> rotation matrix (3, 3)."""
    rv = np.asarray(rv, dtype=float)
    theta = float(np.linalg.norm(rv))
    if theta < _EPS:
        return np.eye(3) + skew(rv)
    k = skew(rv / theta)
    return np.eye(3) + np.sin(theta) * k + (1.0 - np.cos(theta)) * (k @ k)


def matrix_to_rotvec(r: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) -> rotation vector (3,), angle in [0, pi]."""
    return quat_to_rotvec(matrix_to_quat(r))


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) -> unit quaternion (w, x, y, z) with w >= 0."""
    r = np.asarray(r, dtype=float)
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0.0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array(
            [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
        )
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = np.array(
            [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
        )
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = np.array(
            [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
        )
    else:
        s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = np.array(
            [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
        )
    q /= np.linalg.norm(q)
    return q if q[0] >= 0.0 else -q


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z), any norm > 0 -> rotation matrix (3, 3)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) -> rotation vector, taking the shorter way round."""
    q = np.asarray(q, dtype=float) / np.linalg.norm(q)
    if q[0] < 0.0:
        q = -q
    s = float(np.linalg.norm(q[1:]))
    if s < _EPS:
        return 2.0 * q[1:]
    return q[1:] / s * (2.0 * np.arctan2(s, q[0]))


def rotvec_to_quat(rv: np.ndarray) -> np.ndarray:
    """Rotation vector -> unit quaternion (w, x, y, z)."""
    rv = np.asarray(rv, dtype=float)
    theta = float(np.linalg.norm(rv))
    if theta < _EPS:
        q = np.array([1.0, *(0.5 * rv)])
        return q / np.linalg.norm(q)
    return np.array([np.cos(theta / 2), *(np.sin(theta / 2) * rv / theta)])


def make_pose(position: np.ndarray, rotation: np.ndarray | None = None) -> np.ndarray:
    """Build a 4x4 pose from a position (3,) and a rotation matrix (3, 3) (identity if None)."""
    t = np.eye(4)
    t[:3, 3] = position
    if rotation is not None:
        t[:3, :3] = rotation
    return t


def pose_from_pos_quat(position: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """Build a 4x4 pose from a position and a (w, x, y, z) quaternion."""
    return make_pose(position, quat_to_matrix(quat))


def pose_from_pos_rotvec(position: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """Build a 4x4 pose from a position and a rotation vector."""
    return make_pose(position, rotvec_to_matrix(rotvec))


def pose_to_pos_rotvec(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split a pose into (position (3,), rotation vector (3,))."""
    return pose[:3, 3].copy(), matrix_to_rotvec(pose[:3, :3])


def pose_vector(pose: np.ndarray) -> np.ndarray:
    """(7,) position + quaternion (w, x, y, z) of a 4x4 pose: a dataset's ``ee_pose`` row."""
    return np.concatenate([pose[:3, 3], matrix_to_quat(pose[:3, :3])])


def invert(pose: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform, without a general matrix inverse."""
    out = np.eye(4)
    r = pose[:3, :3]
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ pose[:3, 3]
    return out


def relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The transform ``a^-1 b``: b expressed in a's frame."""
    return invert(a) @ b


def pregrasp_of(pose: np.ndarray, offset: float) -> np.ndarray:
    """The pose moved ``offset`` metres back along its own approach (+z) axis.

    For a grasp this is its pregrasp; a negative offset moves the pose forward.
    """
    pre = np.array(pose, dtype=np.float64, copy=True)
    pre[:3, 3] -= offset * pre[:3, 2]
    return pre


def rotation_error(r_target: np.ndarray, r_current: np.ndarray) -> np.ndarray:
    """World-frame rotation vector that turns ``r_current`` into ``r_target``."""
    return matrix_to_rotvec(r_target @ r_current.T)


def angle_between(r_a: np.ndarray, r_b: np.ndarray) -> float:
    """Geodesic angle (radians) between two rotation matrices."""
    c = (np.trace(r_a.T @ r_b) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


class PoseInterpolator:
    """Poses between ``a`` (s=0) and ``b`` (s=1): linear in translation, slerp in rotation.

    The end quaternions and the arc between them are computed once, so that a motion stepped
    at 500 Hz pays only for two sines and a weighted sum at each step (:meth:`pos_quat`).
    """

    def __init__(self, a: np.ndarray, b: np.ndarray) -> None:
        self._p0, self._p1 = a[:3, 3].copy(), b[:3, 3].copy()
        self._dp = self._p1 - self._p0
        self._q0 = matrix_to_quat(a[:3, :3])
        q1 = matrix_to_quat(b[:3, :3])
        dot = float(np.dot(self._q0, q1))
        if dot < 0.0:  # take the shorter arc
            q1, dot = -q1, -dot
        self._q1 = q1
        self._omega = math.acos(min(dot, 1.0))
        self._linear = dot > 1.0 - 1e-9  # nearly equal: normalised lerp avoids 0 / 0
        self._sin_omega = math.sin(self._omega)

    def pos_quat(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) and unit quaternion (w, x, y, z) at ``s``."""
        pos = self._p0 + s * self._dp
        if self._linear:
            q = self._q0 + s * (self._q1 - self._q0)
            return pos, q / np.linalg.norm(q)
        w0 = math.sin((1.0 - s) * self._omega) / self._sin_omega
        w1 = math.sin(s * self._omega) / self._sin_omega
        return pos, w0 * self._q0 + w1 * self._q1

    def pos_quats(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (N, 3) and unit quaternions (N, 4) at each of ``s`` (N,): a whole motion
        at once. The same arithmetic as :meth:`pos_quat`, value for value."""
        s = np.asarray(s, dtype=np.float64)
        pos = self._p0 + s[:, None] * self._dp
        if self._linear:
            q = self._q0 + s[:, None] * (self._q1 - self._q0)
            # One norm per row, as pos_quat takes it: a norm along an axis sums differently
            # and may differ in the last bit, and a motion replayed from a stored state must
            # follow the same targets. The same holds for math.sin below.
            norms = np.array([np.linalg.norm(row) for row in q])
            return pos, q / norms[:, None]
        omega, sin_omega = self._omega, self._sin_omega
        w0 = np.array([math.sin((1.0 - v) * omega) for v in s.tolist()]) / sin_omega
        w1 = np.array([math.sin(v * omega) for v in s.tolist()]) / sin_omega
        return pos, w0[:, None] * self._q0 + w1[:, None] * self._q1

    def __call__(self, s: float) -> np.ndarray:
        pos, q = self.pos_quat(s)
        return make_pose(pos, quat_to_matrix(q))


def interpolate(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """Pose between a (s=0) and b (s=1): linear in translation, slerp in rotation."""
    return PoseInterpolator(a, b)(s)
