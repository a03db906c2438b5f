"""The impedance law's arithmetic, compiled: one call per physics step instead of twenty.

At 500 Hz the controller's cost is the number of Python calls it makes, not its arithmetic
(a 6 x 7 Jacobian); numba compiles these loops once (cached on disk), and MuJoCo's control
callback (:mod:`pvp.sim.control_callback`) calls :func:`arm_torques` once per step. Every
array is float64; rotation matrices are the row-major 9-vectors MuJoCo stores.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def arm_torques(
    world_jac,
    first,
    xpos,
    xmat,
    target_pos,
    target_quat,
    qpos,
    qvel,
    bias,
    gains,
    pull_gains,
    reg,
    limits,
    out,
):
    """tau = J^T (K e - D v) + N pull + bias on the arm's dofs, clipped to ``limits``.

    Args:
        world_jac: The TCP site's Jacobian (6, nv) in the world frame, MuJoCo's layout. Only
            the arm's columns are read: the TCP hangs from the arm's chain alone, so every
            other column is zero.
        first: The arm's first dof; its ``len(qpos)`` dofs follow one another.
        xpos, xmat: The TCP's position (3,) and rotation (9,).
        target_pos, target_quat: The target pose; the quaternion is (w, x, y, z).
        qpos, qvel, bias: The arm's joint positions, velocities and ``qfrc_bias``.
        gains: [K, -D] (6, 12) in the TCP frame.
        pull_gains: (stiffness, damping, posture...) of the joint-space pull (2 + n,).
        reg: Regularisation of J J^T in the null-space projector.
        limits: Torque limits (n,).
        out: The torques (n,), written in place and returned.
    """
    jac = _in_tcp_frame(world_jac, first, len(qpos), xmat)
    err_twist = np.empty(12)
    _pose_error(xpos, xmat, target_pos, target_quat, err_twist)
    err_twist[6:] = jac @ qvel
    wrench = gains @ err_twist
    pull = pull_gains[0] * (pull_gains[2:] - qpos) - pull_gains[1] * qvel
    # N pull = pull - J^T (J J^T + reg I)^-1 J pull: the posture cannot move the TCP.
    jjt = jac @ jac.T
    for i in range(6):
        jjt[i, i] += reg
    wrench -= _cholesky_solve(jjt, jac @ pull)
    tau = jac.T @ wrench + pull + bias
    for j in range(len(tau)):
        out[j] = min(max(tau[j], -limits[j]), limits[j])
    return out


@njit(cache=True)
def _in_tcp_frame(world_jac, first, n, xmat):
    """The arm's columns of the Jacobian with both halves rotated into the TCP frame."""
    jac = np.zeros((6, n))
    for half in (0, 3):
        for row in range(3):
            for col in range(n):
                total = 0.0
                for k in range(3):
                    total += xmat[3 * k + row] * world_jac[half + k, first + col]
                jac[half + row, col] = total
    return jac


@njit(cache=True)
def _pose_error(xpos, xmat, target_pos, target_quat, out):
    """Position error and rotation vector e (target = current exp(e)), both in the TCP frame,
    into ``out[:6]``."""
    for row in range(3):
        total = 0.0
        for k in range(3):
            total += xmat[3 * k + row] * (target_pos[k] - xpos[k])
        out[row] = total
    w, x, y, z = _matrix_quat(xmat)
    tw, tx, ty, tz = target_quat[0], target_quat[1], target_quat[2], target_quat[3]
    # The difference conj(current) * target, as MuJoCo's mju_subQuat forms it.
    dw = w * tw + x * tx + y * ty + z * tz
    dx = w * tx - x * tw - y * tz + z * ty
    dy = w * ty + x * tz - y * tw - z * tx
    dz = w * tz - x * ty + y * tx - z * tw
    sin_half = np.sqrt(dx * dx + dy * dy + dz * dz)
    angle = 2.0 * np.arctan2(sin_half, dw)
    if angle > np.pi:
        angle -= 2.0 * np.pi
    scale = angle / sin_half if sin_half > 0.0 else 0.0
    out[3], out[4], out[5] = dx * scale, dy * scale, dz * scale


@njit(cache=True)
def _matrix_quat(m):
    """The unit quaternion of a row-major rotation matrix (Shepperd's method)."""
    trace = m[0] + m[4] + m[8]
    if trace > 0.0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = (0.25 * s, (m[7] - m[5]) / s, (m[2] - m[6]) / s, (m[3] - m[1]) / s)
    elif m[0] > m[4] and m[0] > m[8]:
        s = 2.0 * np.sqrt(1.0 + m[0] - m[4] - m[8])
        q = ((m[7] - m[5]) / s, 0.25 * s, (m[1] + m[3]) / s, (m[2] + m[6]) / s)
    elif m[4] > m[8]:
        s = 2.0 * np.sqrt(1.0 + m[4] - m[0] - m[8])
        q = ((m[2] - m[6]) / s, (m[1] + m[3]) / s, 0.25 * s, (m[5] + m[7]) / s)
    else:
        s = 2.0 * np.sqrt(1.0 + m[8] - m[0] - m[4])
        q = ((m[3] - m[1]) / s, (m[2] + m[6]) / s, (m[5] + m[7]) / s, 0.25 * s)
    norm = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm


@njit(cache=True)
def _cholesky_solve(a, b):
    """x with a x = b for a symmetric positive definite ``a`` (overwritten by its factor)."""
    n = len(b)
    for i in range(n):
        for j in range(i + 1):
            total = a[i, j]
            for k in range(j):
                total -= a[i, k] * a[j, k]
            a[i, j] = np.sqrt(total) if i == j else total / a[j, j]
    x = b.copy()
    for i in range(n):  # L y = b
        for k in range(i):
            x[i] -= a[i, k] * x[k]
        x[i] /= a[i, i]
    for i in range(n - 1, -1, -1):  # L^T x = y
        for k in range(i + 1, n):
            x[i] -= a[k, i] * x[k]
        x[i] /= a[i, i]
    return x
