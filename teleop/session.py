"""A kinesthetic teaching session: target pose -> mink IK -> impedance controller -> recorder.

Whoever drives the session (the browser view's simulation thread, the simulated teacher, a
test) only calls :meth:`TeachingSession.set_target`, :meth:`~TeachingSession.set_gripper`, the
recording methods, and :meth:`~TeachingSession.advance` to let simulated time pass. Everything
runs on the thread that owns the ``MjData``.

Each control tick (a periodic hook in sim time) solves IK from the arm's *measured* joints to
the latest target. A converged solution becomes the impedance controller's Cartesian target
(its forward kinematics) and null-space posture (its joints), so the arm follows physically:
contact with the rack pushes back exactly as it does during PvP collection. A target the IK
cannot reach leaves the controller at the last good pose and says so in :attr:`status`.

Recording samples at 5 Hz in sim time: wrist RGB frame, TCP pose, gripper command, finger
opening and full sim state. :func:`recording_to_episode` turns the samples into the dataset's
episode with the same action definition as PvP (:mod:`pvp.reversal`).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from pvp.dataset import AttrValue, DatasetWriter, EpisodeData
from pvp.errors import ArrayError, ConfigError
from pvp.reversal import (
    GRIPPER_CLOSED,
    GRIPPER_OPEN,
    action_vectors,
    relative_actions,
)
from pvp.se3 import angle_between, interpolate, pose_vector
from pvp.sim.controller import STIFF, Stiffness
from pvp.sim.panda import HOME_Q
from pvp.timing import POLICY_RATE_HZ
from pvp.world import World
from teleop.errors import TeachingError
from teleop.ik import ArmIK, IKConfig, IKResult

log = logging.getLogger(__name__)

RECORD_RATE_HZ = POLICY_RATE_HZ


@dataclass(frozen=True)
class SessionConfig:
    """How the session turns targets into arm motion and samples.

    Attributes:
        control_rate_hz: IK ticks per simulated second. 50 Hz is faster than a hand moves a
            mouse.
        record_rate_hz: Sampling rate of the recorder (the paper's 5 Hz).
        stiffness: Impedance of the arm while teaching.
        max_speed: The controller target moves toward a new IK pose at most this fast, m/s;
            a handle dropped far away then pulls the arm over, not at it.
        max_angular_speed: Same for rotation, rad/s.
        ik: Settings of the IK solve.
    """

    control_rate_hz: float = 50.0
    record_rate_hz: float = RECORD_RATE_HZ
    stiffness: Stiffness = STIFF
    max_speed: float = 0.5
    max_angular_speed: float = 2.0
    ik: IKConfig = field(default_factory=IKConfig)

    def __post_init__(self) -> None:
        if not 1.0 <= self.control_rate_hz <= 500.0:
            raise ConfigError(f"control_rate_hz must be in [1, 500], got {self.control_rate_hz}")
        if not 0.5 <= self.record_rate_hz <= 120.0:
            raise ConfigError(f"record_rate_hz must be in [0.5, 120], got {self.record_rate_hz}")
        if not (0 < self.max_speed <= 5.0 and 0 < self.max_angular_speed <= 20.0):
            raise ConfigError("max_speed must be in (0, 5] m/s, max_angular_speed in (0, 20]")


@dataclass(frozen=True)
class Recording:
    """The raw 5 Hz samples of one demonstration (N samples).

    Attributes:
        times: (N,) sim seconds.
        poses: (N, 4, 4) TCP poses.
        gripper: (N,) gripper command at each sample, 1 closed / 0 open.
        frames: (N, 128, 128, 3) uint8 wrist RGB.
        states: (N, S) full sim states (``mjSTATE_INTEGRATION``).
        finger_opening: (N,) distance between the pads, metres.
    """

    times: np.ndarray
    poses: np.ndarray
    gripper: np.ndarray
    frames: np.ndarray
    states: np.ndarray
    finger_opening: np.ndarray

    @property
    def num_steps(self) -> int:
        """Actions this recording yields (samples - 1)."""
        return max(0, len(self.times) - 1)


def recording_to_episode(
    rec: Recording, attrs: Mapping[str, AttrValue] | None = None
) -> EpisodeData:
    """The episode of a recording: T = N - 1 steps.

    Step k observes sample k and acts ``a_k = [t, rotvec](P_k^-1 P_{k+1})`` with the gripper
    command in force at sample k+1, so ``compose_actions(P_0, actions)`` gives back the
    recorded poses (as PvP's ``T_{k+1} = T_k dT_k``).

    Args:
        rec: The samples.
        attrs: The episode's attributes.

    Returns:
        ``actions`` (T, 7), ``states`` (T, S), and ``obs`` with ``wrist_rgb``
        (T, 128, 128, 3), ``ee_pose`` (T, 7) position + quaternion wxyz, ``gripper`` (T, 1)
        and ``finger_opening`` (T, 1).

    Raises:
        TeachingError: Fewer than two samples (nothing to learn from).
    """
    if len(rec.times) < 2:
        raise TeachingError(
            "the demonstration is shorter than one 0.2 s step; record a little longer"
        )
    actions = action_vectors(relative_actions(rec.poses), rec.gripper[1:])
    ee = np.array([pose_vector(p) for p in rec.poses])
    obs = {
        "wrist_rgb": rec.frames[:-1],
        "ee_pose": ee[:-1],
        "gripper": rec.gripper[:-1, None].astype(float),
        "finger_opening": rec.finger_opening[:-1, None],
    }
    return EpisodeData(actions, rec.states[:-1], obs, attrs or {})


class TeachingSession:
    """Guides a :class:`~pvp.world.World`'s arm toward target poses by IK and records
    demonstrations."""

    def __init__(self, world: World, config: SessionConfig | None = None) -> None:
        """Attach to a world (adds a control call at the session's rate).

        Args:
            world: The running world; the session owns its controller target from now. Its
                wrist frames are what a recording stores (a simulated world makes its camera
                on first use, on the thread that records: EGL contexts are per thread). The
                caller keeps the world and closes it.
            config: Session settings.
        """
        self.world = world
        self.config = config or SessionConfig()
        self.ik = ArmIK(tuple(float(v) for v in world.arm_base()), self.config.ik)
        self._target: np.ndarray | None = None
        self._last_good: np.ndarray | None = None
        self._ik_pose: np.ndarray | None = None
        self._last_result: IKResult | None = None
        self._reachable = True
        self._gripper_closed = world.gripper_closed()
        self._samples: dict[str, list] | None = None
        self._record_hook = None
        self.world.set_stiffness(self.config.stiffness)
        self.sync_to_arm()
        self._control_hook = world.every(self.config.control_rate_hz, self._tick)

    # ----- commands ------------------------------------------------------------------------------
    def sync_to_arm(self) -> None:
        """Take the arm's current pose as the target, at the session's stiffness (after a
        reset or a scripted motion such as a start's pick-up)."""
        self.world.set_stiffness(self.config.stiffness)
        pose = self.world.tcp_pose()
        self._target = pose.copy()
        self._last_good = pose.copy()
        self._ik_pose = pose.copy()
        self._reachable = True
        self.world.steer(pose, self.world.arm_joints())
        self._gripper_closed = self.world.gripper_closed()

    def release_arm(self) -> None:
        """Stop steering the controller (for scripted motions such as a reset's grasp).

        :meth:`sync_to_arm` or :meth:`set_target` takes over again.
        """
        self._target = None
        self.world.steer(None, HOME_Q)

    def set_target(self, pose: np.ndarray) -> None:
        """Set the desired TCP pose (4, 4); the next control tick solves IK for it."""
        pose = np.asarray(pose, dtype=float)
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise ArrayError(f"a target pose is a finite 4x4 matrix, got shape {pose.shape}")
        self._target = pose.copy()

    def set_gripper(self, closed: bool) -> None:
        """Command the gripper closed or open (it moves at the gripper's own speed)."""
        self._gripper_closed = bool(closed)
        self.world.set_gripper(self._gripper_closed)

    def advance(self, seconds: float) -> None:
        """Let simulated time pass (physics, controller, IK ticks, recorder)."""
        self.world.wait(seconds)

    # ----- state ---------------------------------------------------------------------------------
    @property
    def target(self) -> np.ndarray | None:
        """The latest requested TCP pose."""
        return None if self._target is None else self._target.copy()

    @property
    def last_good_target(self) -> np.ndarray | None:
        """The latest target the IK reached: where the arm is being held."""
        return None if self._last_good is None else self._last_good.copy()

    @property
    def reachable(self) -> bool:
        """False while the latest target is out of the IK's reach."""
        return self._reachable

    @property
    def gripper_closed(self) -> bool:
        """The latest gripper command."""
        return self._gripper_closed

    @property
    def last_ik(self) -> IKResult | None:
        """The latest IK result."""
        return self._last_result

    @property
    def status(self) -> str:
        """One line: recording or not, steps so far, and whether the target is reachable."""
        parts = [f"recording, {self.steps_recorded} steps" if self.recording else "not recording"]
        if not self._reachable:
            parts.append("target out of reach: holding the last good pose")
        return "; ".join(parts)

    # ----- control tick --------------------------------------------------------------------------
    def _tick(self, _t: float) -> None:
        if self._target is None:
            return
        result = self.ik.solve(self._target, self.world.arm_joints())
        self._last_result = result
        if not result.converged:
            if self._reachable:
                log.info("IK target out of reach (%.3f m off); holding", result.position_error)
            self._reachable = False
            return
        self._reachable = True
        self._last_good = self._target.copy()
        # Rate-limit the controller target toward the IK pose.
        current = self.world.target_pose()
        period = 1.0 / self.config.control_rate_hz
        dist = float(np.linalg.norm(result.tcp_pose[:3, 3] - current[:3, 3]))
        angle = angle_between(result.tcp_pose[:3, :3], current[:3, :3])
        s = min(
            1.0,
            self.config.max_speed * period / max(dist, 1e-12),
            self.config.max_angular_speed * period / max(angle, 1e-12),
        )
        step = result.tcp_pose if s >= 1.0 else interpolate(current, result.tcp_pose, s)
        self.world.steer(step, result.q)
        self._ik_pose = result.tcp_pose

    # ----- recording -----------------------------------------------------------------------------
    @property
    def recording(self) -> bool:
        """Whether a demonstration is being recorded."""
        return self._samples is not None

    @property
    def steps_recorded(self) -> int:
        """Steps (actions) recorded so far in the current demonstration."""
        return 0 if self._samples is None else max(0, len(self._samples["times"]) - 1)

    def wrist_image(self) -> np.ndarray:
        """A wrist-camera frame now (128, 128, 3) uint8 (for the view's side panel)."""
        return self.world.wrist_frame()

    def _sample(self, t: float) -> None:
        s = self._samples
        assert s is not None
        s["times"].append(t)
        s["poses"].append(self.world.tcp_pose())
        s["gripper"].append(GRIPPER_CLOSED if self._gripper_closed else GRIPPER_OPEN)
        s["frames"].append(self.world.wrist_frame())
        s["states"].append(self.world.state())
        s["finger_opening"].append(self.world.finger_opening())

    def start_recording(self) -> None:
        """Start a demonstration with a first sample now; then every 1/record_rate_hz s.

        Raises:
            TeachingError: Already recording.
        """
        if self._samples is not None:
            raise TeachingError("already recording; stop and save or discard first")
        keys = ("times", "poses", "gripper", "frames", "states", "finger_opening")
        self._samples = {k: [] for k in keys}
        now = self.world.time
        self._sample(now)
        rate = self.config.record_rate_hz
        self._record_hook = self.world.every(rate, self._sample, first=now + 1.0 / rate)

    def _end(self) -> dict[str, list]:
        if self._samples is None:
            raise TeachingError("not recording; press Record first")
        if self._record_hook is not None:
            self.world.cancel(self._record_hook)
            self._record_hook = None
        samples, self._samples = self._samples, None
        return samples

    def stop_recording(self) -> Recording:
        """Stop and return the samples (nothing is written).

        Raises:
            TeachingError: Not recording.
        """
        s = self._end()
        return Recording(
            times=np.asarray(s["times"], dtype=float),
            poses=np.asarray(s["poses"], dtype=float),
            gripper=np.asarray(s["gripper"], dtype=float),
            frames=np.asarray(s["frames"], dtype=np.uint8),
            states=np.asarray(s["states"], dtype=float),
            finger_opening=np.asarray(s["finger_opening"], dtype=float),
        )

    def discard(self) -> None:
        """Stop recording and drop the samples (a no-op when not recording)."""
        if self._samples is not None:
            self._end()

    def save(
        self,
        writer: DatasetWriter,
        rec: Recording,
        episode_attrs: Mapping[str, AttrValue] | None = None,
    ) -> int:
        """Write a recording as one episode; returns its index.

        Args:
            writer: The dataset.
            rec: The samples.
            episode_attrs: More scalars for the episode, after its ``teach_rate_hz``.

        Raises:
            TeachingError: The recording is too short.
        """
        attrs: dict[str, AttrValue] = {"teach_rate_hz": float(self.config.record_rate_hz)}
        attrs.update(episode_attrs or {})
        return writer.add_episode(recording_to_episode(rec, attrs))

    def close(self) -> None:
        """Detach from the world (stops the session's calls; the world stays open)."""
        self.discard()
        self.world.cancel(self._control_hook)
