"""Cartesian impedance control of the Panda's tool-centre point, run every physics step.

    tau = J^T (K e - D v) + N (k_n (q_0 - q) - d_n qdot) + c(q, qdot)

``e`` is the pose error (position; rotation vector of R_target R^T), ``v`` the TCP twist,
``N`` the null-space projector of J^T, and ``c`` MuJoCo's ``qfrc_bias`` (gravity and Coriolis
of the arm alone: a held object's weight is left uncompensated, as on the real robot).
K and D are diagonal in the TCP frame, so "compliant in rotation" means about the TCP's axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pvp.errors import ConfigError
from pvp.sim.panda import HOME_Q, TORQUE_LIMITS


@dataclass(frozen=True)
class Stiffness:
    """Per-axis task-space stiffness in the TCP frame.

    Attributes:
        translation: N/m along TCP x, y, z.
        rotation: N m/rad about TCP x, y, z.
    """

    translation: tuple[float, float, float] = (1000.0, 1000.0, 1000.0)
    rotation: tuple[float, float, float] = (50.0, 50.0, 50.0)

    def __post_init__(self) -> None:
        if len(self.translation) != 3 or len(self.rotation) != 3:
            raise ConfigError("stiffness needs three translational and three rotational values")
        if min(self.translation) < 0 or min(self.rotation) < 0:
            raise ConfigError("stiffness values must be >= 0")
        if max(self.translation) > 5000 or max(self.rotation) > 300:
            raise ConfigError("stiffness above 5000 N/m or 300 N m/rad is unstable at 500 Hz")

    @staticmethod
    def uniform(translation: float, rotation: float) -> Stiffness:
        """The same stiffness on every axis."""
        return Stiffness((translation,) * 3, (rotation,) * 3)


STIFF = Stiffness()
MINIMAL = Stiffness.uniform(20.0, 2.0)  # CCG: the contacts, not the arm, place the closing hand
ROTATION_COMPLIANT = Stiffness((1000.0, 1000.0, 1000.0), (15.0, 15.0, 15.0))  # retrieval


@dataclass(frozen=True)
class ControllerConfig:
    """Gains that are not per-axis stiffness.

    Attributes:
        damping_ratio: Damping relative to critical for the nominal masses below.
        nominal_mass: Effective translational mass at the TCP used to derive damping, kg.
        nominal_inertia: Effective rotational inertia at the TCP, kg m^2.
        nullspace_stiffness: Joint-space pull toward the posture, N m/rad.
        nullspace_damping: N m s/rad.
    """

    damping_ratio: float = 1.0
    nominal_mass: float = 3.0
    nominal_inertia: float = 0.05
    nullspace_stiffness: float = 10.0
    nullspace_damping: float = 2.0


class CartesianImpedanceController:
    """Computes arm torques each step; owns only preallocated buffers, never the MjData."""

    def __init__(
        self,
        model: mujoco.MjModel,
        site_id: int,
        dof_adr: np.ndarray,
        config: ControllerConfig | None = None,
    ) -> None:
        self.model = model
        self.site_id = site_id
        self.dof_adr = np.asarray(dof_adr)
        # Arm dofs stored contiguously (they are, first in the model): plain slices are views,
        # fancy indexing would copy at every step.
        first = int(self.dof_adr[0])
        contiguous = np.array_equal(self.dof_adr, np.arange(first, first + len(self.dof_adr)))
        self._dofs = slice(first, first + len(self.dof_adr)) if contiguous else self.dof_adr
        self.config = config or ControllerConfig()
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._jac = np.zeros((6, 7))
        self._limits = np.asarray(TORQUE_LIMITS, dtype=float)
        self._neg_limits = -self._limits
        self.posture = np.asarray(HOME_Q, dtype=float).copy()
        self.target_pos = np.zeros(3)
        self._target_rot = np.eye(3)
        self._rot_stale = False  # _target_rot lags _target_quat (built on demand)
        self._target_quat = np.array([1.0, 0.0, 0.0, 0.0])
        self._quat = np.zeros(4)
        self._rot_err = np.zeros(3)
        self._err = np.zeros(6)
        self._wrench = np.zeros(6)
        self._jjt = np.zeros((6, 6))
        self._ns_rhs = np.zeros(6)
        self._ns_sol = np.zeros(6)
        self._reg = 1e-4
        self._k = np.zeros(6)
        self._d = np.zeros(6)
        self.set_stiffness(STIFF)
        self.last_torque = np.zeros(7)

    def set_stiffness(self, stiffness: Stiffness) -> None:
        """Change K (and the matching critical damping) at run time."""
        cfg = self.config
        kt, kr = np.asarray(stiffness.translation), np.asarray(stiffness.rotation)
        self._k[:3], self._k[3:] = kt, kr
        self._d[:3] = 2.0 * cfg.damping_ratio * np.sqrt(kt * cfg.nominal_mass)
        self._d[3:] = 2.0 * cfg.damping_ratio * np.sqrt(kr * cfg.nominal_inertia)
        self.stiffness = stiffness

    def set_target(self, pose: np.ndarray) -> None:
        """Set the TCP target pose (4x4, world frame)."""
        self.target_pos[:] = pose[:3, 3]
        self._target_rot[:] = pose[:3, :3]
        self._rot_stale = False
        mujoco.mju_mat2Quat(self._target_quat, self._target_rot.ravel())

    def set_target_pos_quat(self, pos: np.ndarray, quat: np.ndarray) -> None:
        """Set the TCP target from a position and a unit quaternion (w, x, y, z): the cheap
        path for motions stepped at every physics step."""
        self.target_pos[:] = pos
        self._target_quat[:] = quat
        self._rot_stale = True

    @property
    def target_rot(self) -> np.ndarray:
        """The target orientation (3, 3). The torque law needs only the quaternion, so a
        motion stepped at 500 Hz builds the matrix only when someone reads it."""
        if self._rot_stale:
            mujoco.mju_quat2Mat(self._target_rot.reshape(9), self._target_quat)
            self._rot_stale = False
        return self._target_rot

    def compute(self, data: mujoco.MjData) -> np.ndarray:
        """Arm torques (7,) for the current state, clipped to the Panda's limits."""
        m, cfg, dofs = self.model, self.config, self._dofs
        mujoco.mj_jacSite(m, data, self._jacp, self._jacr, self.site_id)
        jac = self._jac
        jac[:3] = self._jacp[:, dofs]
        jac[3:] = self._jacr[:, dofs]
        r = data.site_xmat[self.site_id].reshape(3, 3)
        qvel = data.qvel[dofs]
        qpos = data.qpos[dofs]  # arm joints are hinges: qpos and dof addresses agree

        # Errors and twist in the TCP frame, where the per-axis gains act. mju_subQuat gives
        # the rotation vector e with target = current * exp(e), i.e. e in the current frame.
        err = self._err
        err[:3] = (self.target_pos - data.site_xpos[self.site_id]) @ r
        mujoco.mju_mat2Quat(self._quat, data.site_xmat[self.site_id])
        mujoco.mju_subQuat(self._rot_err, self._target_quat, self._quat)
        err[3:] = self._rot_err
        twist = (jac @ qvel).reshape(2, 3) @ r  # both halves in the TCP frame
        wrench_tcp = self._k * err - self._d * twist.reshape(6)
        w = self._wrench
        np.matmul(wrench_tcp.reshape(2, 3), r.T, out=w.reshape(2, 3))  # back to the world

        # Null space of J^T (damped pseudo-inverse): the posture pull cannot move the TCP.
        # N v = v - J^T (J J^T + reg I)^-1 J v, solved by a Cholesky factorisation in place;
        # tau = J^T w + N pull = J^T (w - (J J^T + reg I)^-1 J pull) + pull.
        pull = cfg.nullspace_stiffness * (self.posture - qpos) - cfg.nullspace_damping * qvel
        jjt = self._jjt
        np.matmul(jac, jac.T, out=jjt)
        jjt.flat[::7] += self._reg
        mujoco.mju_cholFactor(jjt, 0.0)
        np.matmul(jac, pull, out=self._ns_rhs)
        mujoco.mju_cholSolve(self._ns_sol, jjt, self._ns_rhs)
        w -= self._ns_sol
        tau = jac.T @ w
        tau += pull
        tau += data.qfrc_bias[dofs]
        np.minimum(tau, self._limits, out=tau)
        np.maximum(tau, self._neg_limits, out=tau)
        self.last_torque = tau
        return tau
