"""Inverse kinematics of the Panda's TCP with mink, on an arm-only model.

The scene model carries the plates' free joints; solving on it would put every free DOF into
the QP. :class:`ArmIK` therefore solves on its own model holding only the arm and hand
(:func:`pvp.sim.panda.arm_model`, built by the same ``add_panda`` at the same base position),
so its ``tcp`` site matches the scene's exactly.

Each :meth:`ArmIK.solve` starts from the given joints and iterates differential IK (FrameTask on
the TCP, PostureTask, ConfigurationLimit, VelocityLimit, daqp) until the TCP is within the
tolerance of the target or the iteration budget runs out.
"""

from __future__ import annotations

from dataclasses import dataclass

import mink
import numpy as np

from pvp.errors import ConfigError
from pvp.se3 import angle_between
from pvp.sim.panda import HOME_Q, JOINT_LIMITS, arm_model

# Franka's published maximum joint speeds, rad/s.
PANDA_MAX_JOINT_SPEED: tuple[float, ...] = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)


@dataclass(frozen=True)
class IKConfig:
    """Settings of the iterated IK solve.

    Attributes:
        position_tolerance: Converged when the TCP is this close to the target, metres.
        rotation_tolerance: ... and its orientation this close, radians.
        max_iterations: Iteration budget per solve; a target not reached within it is
            reported as not converged (out of reach, or too far for one tick).
        step_dt: Integration step of one iteration, seconds. With the velocity limits it caps
            how far the joints may move per iteration (max speed x step_dt).
        frame_position_cost: FrameTask weight on position (per metre).
        frame_orientation_cost: FrameTask weight on orientation (per radian).
        posture_cost: PostureTask weight; small, so it only resolves the redundancy.
        damping: Levenberg-Marquardt damping of the QP (keeps steps sane near singularities).
        limit_margin: Joints are kept this far inside their limits, radians.
    """

    position_tolerance: float = 1e-3
    rotation_tolerance: float = 0.01
    max_iterations: int = 30
    step_dt: float = 0.05
    frame_position_cost: float = 1.0
    frame_orientation_cost: float = 1.0
    posture_cost: float = 1e-3
    damping: float = 1e-3
    limit_margin: float = 0.01

    def __post_init__(self) -> None:
        if not (0 < self.position_tolerance <= 0.05 and 0 < self.rotation_tolerance <= 0.5):
            raise ConfigError("IK tolerances must be in (0, 0.05] m and (0, 0.5] rad")
        if not 1 <= self.max_iterations <= 1000:
            raise ConfigError(f"max_iterations must be in [1, 1000], got {self.max_iterations}")
        if not 0 < self.step_dt <= 1.0:
            raise ConfigError(f"step_dt must be in (0, 1] s, got {self.step_dt}")
        if min(self.frame_position_cost, self.frame_orientation_cost, self.posture_cost) < 0:
            raise ConfigError("IK costs must be >= 0")


@dataclass(frozen=True)
class IKResult:
    """The outcome of one solve.

    Attributes:
        q: Joint targets (7,), radians.
        tcp_pose: Forward kinematics of ``q``: the TCP pose (4, 4) it reaches.
        converged: True if ``tcp_pose`` is within the tolerance of the target.
        position_error: Distance from ``tcp_pose`` to the target, metres.
        rotation_error: Angle between them, radians.
        iterations: Iterations used.
    """

    q: np.ndarray
    tcp_pose: np.ndarray
    converged: bool
    position_error: float
    rotation_error: float
    iterations: int


class ArmIK:
    """Iterated mink IK for the TCP of an arm-only Panda model."""

    def __init__(
        self,
        base_pos: tuple[float, float, float] = (0.0, 0.0, 0.0),
        config: IKConfig | None = None,
        posture: np.ndarray | None = None,
    ) -> None:
        """Build the model, tasks and limits.

        Args:
            base_pos: World position of the arm's base (``link0``), as in the scene.
            config: Solve settings.
            posture: Joint posture (7,) the PostureTask pulls toward; Panda home by default.
        """
        self.config = config or IKConfig()
        cfg = self.config
        self.model = arm_model(base_pos)
        m = self.model
        self._arm_qadr = np.array([m.jnt_qposadr[m.joint(f"joint{i}").id] for i in range(1, 8)])
        self._q = m.qpos0.copy()
        self._q[self._arm_qadr] = HOME_Q
        self.configuration = mink.Configuration(m, self._q)
        self.frame_task = mink.FrameTask(
            "tcp",
            "site",
            position_cost=cfg.frame_position_cost,
            orientation_cost=cfg.frame_orientation_cost,
        )
        self.posture_task = mink.PostureTask(m, cost=cfg.posture_cost)
        self.set_posture(HOME_Q if posture is None else posture)
        self.limits = [
            mink.ConfigurationLimit(m, min_distance_from_limits=cfg.limit_margin),
            mink.VelocityLimit(
                m, {f"joint{i + 1}": v for i, v in enumerate(PANDA_MAX_JOINT_SPEED)}
            ),
        ]
        lo = np.array([r[0] for r in JOINT_LIMITS]) + cfg.limit_margin
        hi = np.array([r[1] for r in JOINT_LIMITS]) - cfg.limit_margin
        self._lo, self._hi = lo, hi

    def set_posture(self, q: np.ndarray) -> None:
        """Set the posture (7,) the redundancy resolves toward."""
        full = self.model.qpos0.copy()
        full[self._arm_qadr] = np.asarray(q, dtype=float)
        self.posture_task.set_target(full)

    def forward(self, q: np.ndarray) -> np.ndarray:
        """TCP pose (4, 4) for arm joints ``q`` (7,)."""
        self._q[self._arm_qadr] = q
        self.configuration.update(self._q)
        return self.configuration.get_transform_frame_to_world("tcp", "site").as_matrix()

    def solve(self, target: np.ndarray, q_start: np.ndarray) -> IKResult:
        """Joint targets that put the TCP at ``target``, starting from ``q_start``.

        Args:
            target: Desired TCP pose (4, 4), world frame.
            q_start: Current arm joints (7,); clipped into the limits first (contact can push
                a physical arm a hair past them, which the QP would reject).

        Returns:
            The result; ``converged`` says whether the tolerance was met.
        """
        cfg = self.config
        target = np.asarray(target, dtype=float)
        self.frame_task.set_target(mink.SE3.from_matrix(target))
        self._q[self._arm_qadr] = np.clip(q_start, self._lo, self._hi)
        conf = self.configuration
        conf.update(self._q)
        iterations = 0
        while True:
            pose = conf.get_transform_frame_to_world("tcp", "site").as_matrix()
            pos_err = float(np.linalg.norm(pose[:3, 3] - target[:3, 3]))
            rot_err = angle_between(pose[:3, :3], target[:3, :3])
            converged = pos_err <= cfg.position_tolerance and rot_err <= cfg.rotation_tolerance
            if converged or iterations >= cfg.max_iterations:
                break
            try:
                vel = mink.solve_ik(
                    conf,
                    [self.frame_task, self.posture_task],
                    cfg.step_dt,
                    "daqp",
                    damping=cfg.damping,
                    limits=self.limits,
                )
            except mink.NoSolutionFound:
                break
            conf.integrate_inplace(vel, cfg.step_dt)
            iterations += 1
        q = conf.q[self._arm_qadr].copy()
        return IKResult(q, pose, converged, pos_err, rot_err, iterations)
