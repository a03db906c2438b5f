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
from pvp.sim.impedance_law import arm_torques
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
NULL_SPACE_REGULARISATION = 1e-4  # added to J J^T's diagonal near singular postures
MINIMAL = Stiffness.uniform(20.0, 2.0)  # the contacts, not the arm, place a pressing hand
# CCG's close: compliant across the pads and in rotation, so the contacts place the closing
# hand; stiff along the approach, so a squeeze on a plate's round rim cannot push it off.
CLOSING = Stiffness((20.0, 20.0, 1000.0), (2.0, 2.0, 2.0))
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


@dataclass(frozen=True)
class LawBuffers:
    """The arrays the compiled law reads and writes for one MjData, as views that stay valid
    while the controller and the data live (every one contiguous float64).

    Attributes:
        xpos, xmat, qpos, qvel, bias: Views into the MjData: the TCP site's position and
            rotation, the arm's joint positions, velocities and ``qfrc_bias``.
        target_pos, target_quat, gains, pull_gains, limits: The controller's target and gains.
        torque: Where the torques go (:attr:`CartesianImpedanceController.last_torque`).
        site_id, first_dof: The TCP site and the arm's first dof.
    """

    xpos: np.ndarray
    xmat: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    bias: np.ndarray
    target_pos: np.ndarray
    target_quat: np.ndarray
    gains: np.ndarray
    pull_gains: np.ndarray
    limits: np.ndarray
    torque: np.ndarray
    site_id: int
    first_dof: int


class CartesianImpedanceController:
    """Computes arm torques each step; owns only preallocated buffers, never the MjData.

    The law runs at every physics step, inside MuJoCo's step (:mod:`pvp.sim.control_callback`
    reads the buffers :meth:`law_buffers` names); :meth:`compute` is the same law called from
    Python, one state at a time.
    """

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
        first, n = int(self.dof_adr[0]), len(self.dof_adr)
        if not np.array_equal(self.dof_adr, np.arange(first, first + n)):
            raise ConfigError("the arm's dofs must be stored contiguously")
        # Arm joints are hinges: their qpos and dof addresses agree, so one slice serves both.
        self._dofs = slice(first, first + n)
        self._first = first
        self.config = config or ControllerConfig()
        self._world_jac = np.zeros((6, model.nv))  # the site Jacobian over every dof
        self._limits = np.asarray(TORQUE_LIMITS, dtype=float)
        # (stiffness, damping, posture): the joint-space pull, one array for the law.
        self._pull_gains = np.zeros(2 + n)
        self._pull_gains[:2] = self.config.nullspace_stiffness, self.config.nullspace_damping
        self.posture = self._pull_gains[2:]
        self.posture[:] = HOME_Q
        self.target_pos = np.zeros(3)
        self._target_rot = np.eye(3)
        self._rot_stale = False  # _target_rot lags _target_quat (built on demand)
        self._target_quat = np.array([1.0, 0.0, 0.0, 0.0])
        self._gains = np.zeros((6, 12))  # [K, -D]: the TCP wrench is one product
        self._bound_to: mujoco.MjData | None = None
        self.set_stiffness(STIFF)
        self.last_torque = np.zeros(n)

    def set_stiffness(self, stiffness: Stiffness) -> None:
        """Change K (and the matching critical damping) at run time."""
        cfg = self.config
        kt, kr = np.asarray(stiffness.translation), np.asarray(stiffness.rotation)
        k = np.concatenate([kt, kr])
        d = np.concatenate(
            [
                2.0 * cfg.damping_ratio * np.sqrt(kt * cfg.nominal_mass),
                2.0 * cfg.damping_ratio * np.sqrt(kr * cfg.nominal_inertia),
            ]
        )
        self._gains[:, :6] = np.diag(k)
        self._gains[:, 6:] = -np.diag(d)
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

    def _bind(self, data: mujoco.MjData) -> None:
        # Views into the MjData, made once: each attribute read builds a new array object.
        dofs, sid = self._dofs, self.site_id
        self._xpos, self._xmat = data.site_xpos[sid], data.site_xmat[sid]
        self._qpos, self._qvel = data.qpos[dofs], data.qvel[dofs]
        self._bias = data.qfrc_bias[dofs]
        self._bound_to = data

    def law_buffers(self, data: mujoco.MjData) -> LawBuffers:
        """The law's arrays for ``data``: what a compiled loop needs to run this controller."""
        if data is not self._bound_to:
            self._bind(data)
        return LawBuffers(
            self._xpos, self._xmat, self._qpos, self._qvel, self._bias, self.target_pos,
            self._target_quat, self._gains, self._pull_gains, self._limits, self.last_torque,
            self.site_id, self._first,
        )  # fmt: skip

    def compute(self, data: mujoco.MjData) -> np.ndarray:
        """Arm torques (7,) for the current state, clipped to the Panda's limits.

        The returned array is the controller's own buffer, overwritten by the next call.
        """
        if data is not self._bound_to:
            self._bind(data)
        world = self._world_jac
        mujoco.mj_jacSite(self.model, data, world[:3], world[3:], self.site_id)
        try:
            return arm_torques(
                world, self._first, self._xpos, self._xmat, self.target_pos, self._target_quat,
                self._qpos, self._qvel, self._bias, self._gains, self._pull_gains,
                NULL_SPACE_REGULARISATION, self._limits, self.last_torque,
            )  # fmt: skip
        except SystemError as exc:
            # A Ctrl-C that lands inside the compiled call comes back wrapped in a SystemError.
            if isinstance(exc.__cause__, KeyboardInterrupt):
                raise KeyboardInterrupt from None
            raise
