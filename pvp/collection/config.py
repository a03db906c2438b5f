"""Typed settings of a PvP collection run; the paper's values are the defaults."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

from pvp.errors import ConfigError
from pvp.noise import NoiseConfig
from pvp.reversal import ReversalConfig
from pvp.seeding import check_seed
from pvp.sim.config import SceneConfig
from pvp.tasks import DEFAULT_TASK, task_named

if TYPE_CHECKING:  # the planner and TR modules load numba, MuJoCo and OpenCV: on first use
    from pvp.grasping.planner import PlannerConfig
    from pvp.grasping.tactile import TactileConfig

Ablation = Literal["naive", "ccg", "ccg+tr"]
ABLATIONS: tuple[str, ...] = ("naive", "ccg", "ccg+tr")
Schedule = Literal["best", "round-robin"]
SCHEDULES: tuple[str, ...] = ("best", "round-robin")
DEFAULT_SCHEDULE: Schedule = "round-robin"
MAX_EPISODES = 100_000  # the most episodes a run collects
MAX_SHUFFLE_EVERY = MAX_EPISODES


def _default_planner(scene: SceneConfig) -> PlannerConfig:
    from pvp.grasping.planner import planner_for

    return planner_for(scene)


def _default_tactile() -> TactileConfig:
    from pvp.grasping.tactile import TactileConfig

    return TactileConfig()


CLEARANCE_SIGMA = 0.025  # m per axis: the paper's N(0, 2.5 cm) around the clearance pose


@dataclass(frozen=True)
class SettleTimes:
    """How long the cycle lets the arm or the fingers come to rest, in seconds.

    Attributes:
        scan: At the scan pose, before the scene camera captures.
        pregrasp: At the pregrasp, before the slow approach.
        contact: After each slow motion next to the object: reaching the grasp, a TR
            correction, backing out of a grasp TR does not trust.
        regrasp_open: For the fingers to open before a TR correction moves the hand.
        let_go_open: For the fingers to open before the hand backs out of a distrusted grasp.
        clearance: At the clearance pose, before the pose log stops.
        drop: For the fingers to open fully around an object that did not come up.
    """

    scan: float = 0.2
    pregrasp: float = 0.2
    contact: float = 0.1
    regrasp_open: float = 0.25
    let_go_open: float = 0.3
    clearance: float = 0.2
    drop: float = 0.5

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if not 0.0 <= getattr(self, f.name) <= 5.0:
                raise ConfigError(f"settle time {f.name} must be in [0, 5] s")


@dataclass(frozen=True)
class CollectionConfig:
    """Everything that decides what a collection run does.

    Attributes:
        task: A task's name (``pvp.tasks``): ``"dishrack"`` or ``"table"``.
        ablation: ``"naive"`` (stiff grasp, no regrasp), ``"ccg"`` (compliant closing) or
            ``"ccg+tr"`` (compliant closing and tactile regrasping, the paper's PvP).
        query: Text naming the objects to collect with ("plates", "green plate", "bowl");
            empty: the task's default query.
        noise: Perturb the first 75 % of the place poses (``pvp.noise``).
        seed: Seed of everything random: camera errors, grasp choice, clearance, noise.
        schedule: Which object each cycle collects (:mod:`pvp.collection.schedule`):
            ``"round-robin"``, the objects the query names in turn (the default, so that
            every object is covered), or ``"best"``, the planner's choice among the grasps
            on all of them (the easiest object dominates).
        shuffle_every: Every this many episodes, between cycles, the plates are re-stood in
            a random arrangement of the rack's slots (a reset of the scene, drawn from the
            seed); 0: never, every plate stays in its own slot.
        clearance_offset: The fixed clearance position, "a set fixed pose above the scene",
            relative to the scene's anchor (m, world frame; see
            :func:`~pvp.collection.start.clearance_anchor`): the same for every object. None:
            the task's default (its record's ``clearance_offset``), above the rack's centre or the
            middle of the table setting, 8 cm toward the robot.
        clearance_sigma: Std of the random translation per axis added to it (m); 2.5 cm.
        approach_speed: TCP speed in free space: back to the scan pose and on to the pregrasp
            (m/s; well below the Panda's 1.7 m/s, and the stiff controller settles in 0.2 s).
        grasp_speed: TCP speed from pregrasp to grasp (m/s).
        regrasp_speed: TCP speed of a TR correction (m/s): slow, the fingers are open around
            the object.
        retrieve_speed: TCP speed while retrieving (m/s); with the clearance distance it sets
            the demonstration length.
        pose_log_hz: Rate of the retrieval pose log (120 Hz, the paper's encoder rate).
        max_regrasps: TR tries at most this many regrasps per grasp.
        misses_before_help: After this many misses in a row a person steps in, as one
            watching the robot would: a plate it keeps failing on without moving it (one it
            sees edge-on, say) is re-stood with the rest of the scene, and the cycle counts
            an intervention. 0: nobody steps in (a miss never resets the scene).
        scan_backoff: How far the hand backs out along its approach before it returns to
            the scan pose (m), so that it leaves the object it let go of straight.
        scan_tolerance: A TCP this close to the scan pose is already there (m).
        settle: Rest times of the cycle's motions.
        planner: Grasp planner settings. None: the task's default for the scene
            (:func:`~pvp.grasping.planner.planner_for`: a rack's approach limit follows how
            far its plates lean, see :func:`~pvp.grasping.planner.dishrack_planner`; the
            table's bowl and cup are grasped on a flared or upright rim, see
            :func:`~pvp.grasping.planner.table_planner`).
        tactile: TR thresholds.
        reversal: dt = 0.2 s and N = 5 release steps.
        noise_config: The augmentation sigmas (used when ``noise`` is on).
        scene: The simulated world, sensing errors included.
    """

    task: str = DEFAULT_TASK
    ablation: Ablation = "ccg+tr"
    query: str = ""
    noise: bool = False
    seed: int = 0
    schedule: Schedule = DEFAULT_SCHEDULE
    shuffle_every: int = 0
    clearance_offset: tuple[float, float, float] | None = None
    clearance_sigma: float = CLEARANCE_SIGMA
    approach_speed: float = 0.4
    grasp_speed: float = 0.08
    regrasp_speed: float = 0.04
    retrieve_speed: float = 0.08
    pose_log_hz: float = 120.0
    max_regrasps: int = 3
    misses_before_help: int = 5
    scan_backoff: float = 0.08
    scan_tolerance: float = 0.01
    settle: SettleTimes = field(default_factory=SettleTimes)
    planner: PlannerConfig | None = None
    tactile: TactileConfig = field(default_factory=_default_tactile)
    reversal: ReversalConfig = field(default_factory=ReversalConfig)
    noise_config: NoiseConfig = field(default_factory=NoiseConfig)
    scene: SceneConfig | None = None

    def __post_init__(self) -> None:
        task = task_named(self.task)
        if self.ablation not in ABLATIONS:
            raise ConfigError(
                f"unknown ablation {self.ablation!r}: valid ablations are {', '.join(ABLATIONS)}"
            )
        if not self.query:
            object.__setattr__(self, "query", task.default_query)
        if self.clearance_offset is None:
            object.__setattr__(self, "clearance_offset", task.clearance_offset)
        if len(self.clearance_offset) != 3:
            raise ConfigError("clearance_offset must be three numbers (x, y, z) in metres")
        object.__setattr__(self, "clearance_offset", tuple(map(float, self.clearance_offset)))
        if self.scene is None:
            object.__setattr__(self, "scene", SceneConfig(task=self.task))
        elif self.scene.task != self.task:
            raise ConfigError(f"scene config is for task {self.scene.task!r}, not {self.task!r}")
        if self.planner is None:
            object.__setattr__(self, "planner", _default_planner(self.scene))
        check_seed(self.seed)
        self._check_coverage()
        if not 0.0 <= self.clearance_sigma <= 0.1:
            raise ConfigError("clearance_sigma must be in [0, 0.1] m")
        for name in ("approach_speed", "grasp_speed", "regrasp_speed", "retrieve_speed"):
            if not 0.005 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"{name} must be in [0.005, 1.0] m/s")
        if not 30.0 <= self.pose_log_hz <= 1000.0:
            raise ConfigError("pose_log_hz must be in [30, 1000] Hz")
        if not 0 <= self.max_regrasps <= 10:
            raise ConfigError("max_regrasps must be in [0, 10]")
        if not 0 <= self.misses_before_help <= 100:
            raise ConfigError("misses_before_help must be in [0, 100]")
        if not (0.0 <= self.scan_backoff <= 0.3 and 0.001 <= self.scan_tolerance <= 0.1):
            raise ConfigError(
                "scan_backoff must be in [0, 0.3] m and scan_tolerance in [0.001, 0.1] m"
            )

    def _check_coverage(self) -> None:
        if self.schedule not in SCHEDULES:
            raise ConfigError(
                f"unknown schedule {self.schedule!r}: valid schedules are {', '.join(SCHEDULES)}"
            )
        every = self.shuffle_every
        if isinstance(every, bool) or not isinstance(every, int) or every < 0:
            raise ConfigError(
                f"--shuffle-every must be a whole number of episodes >= 0, got {every!r}"
            )
        if every > MAX_SHUFFLE_EVERY:
            raise ConfigError(f"--shuffle-every must be at most {MAX_SHUFFLE_EVERY}, got {every}")
        if every and not task_named(self.task).has_rack:
            raise ConfigError(
                f"--shuffle-every re-stands the rack's plates; --task {self.task} has no rack"
            )

    @property
    def ccg(self) -> bool:
        """Compliant control while closing the gripper."""
        return self.ablation in ("ccg", "ccg+tr")

    @property
    def tr(self) -> bool:
        """Tactile regrasping."""
        return self.ablation == "ccg+tr"

    def to_json_dict(self) -> dict[str, Any]:
        """Every setting as plain JSON data (stored in the dataset's attributes)."""
        return json.loads(json.dumps(dataclasses.asdict(self)))
