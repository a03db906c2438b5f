"""The simulated scene a pick-up runs in: the scene, its robot, cameras and tactile sensor.

PvP collection, the simulated teacher, the teach view and evaluation's starts all pick objects
up from a :class:`SimBundle` (:func:`pvp.collection.start.pick_up`); the PvP cycle
(:class:`pvp.collection.cycle.PvPCycle`) is one user among them. The bundle builds the
simulation; a pick-up's motions drive its :attr:`SimBundle.world`, a :class:`~pvp.world.World`,
and read the scene only for what the simulation alone knows (the objects to plan on, where they
stand). The bundle also keeps what a person keeps on the real bench: the rack's arrangement now
and the state an intervention resets to.
"""

from __future__ import annotations

import logging

from pvp.errors import ConfigError
from pvp.grasping.query import select_objects
from pvp.seeding import CollectionStreams, SeedTree
from pvp.sim.arrangement import restand_plates
from pvp.sim.controller import STIFF
from pvp.sim.robot import SimRobot
from pvp.sim.scene import Scene, build_scene
from pvp.sim.sensors import SceneCamera, TactileSensor, WristCamera
from pvp.sim.world import SimWorld

from .config import CollectionConfig
from .schedule import arrangement, arrangement_index, scheduled_query

logger = logging.getLogger(__name__)


def collection_scene(cfg: CollectionConfig) -> Scene:
    """Build the run's scene and check that its query names only things to pick up.

    A fixture (the table's dinner plate and coaster, which other objects are placed on) is
    never grasped: the planner proposes grasps on movable objects only, so a run collecting
    with one would fail every cycle.

    Raises:
        UnknownObjectError: The query names nothing in the scene (the message lists it).
        ConfigError: The query names a fixture.
    """
    scene = build_scene(cfg.scene)
    objects = list(scene.objects.values())
    fixtures = [o.name for o in select_objects(cfg.query, objects) if not o.movable]
    if fixtures:
        movable = [o.name for o in objects if o.movable]
        raise ConfigError(
            f"--query {cfg.query!r} names {', '.join(fixtures)}, which other objects are placed "
            f"on and is never picked up; name what to pick up: {', '.join(movable)}"
        )
    return scene


class SimBundle:
    """One simulated scene with its robot and sensors. Use as a context manager (it owns
    renderers); make it on the thread that will render (its cameras hold EGL contexts)."""

    def __init__(
        self,
        cfg: CollectionConfig,
        streams: CollectionStreams | None = None,
        scene: Scene | None = None,
    ) -> None:
        """Build the scene (unless given) and the sensors.

        Args:
            cfg: The run's settings.
            streams: Where the randomness comes from; a new run's
                (``SeedTree(cfg.seed).collection()``) when None. The camera's calibration
                depends on the seed alone, so a resumed run sees the same miscalibrated camera.
            scene: A freshly built scene from :func:`collection_scene`, or None to build one.

        Raises:
            UnknownObjectError: The query names nothing in the scene.
        """
        streams = streams if streams is not None else SeedTree(cfg.seed).collection()
        self.cfg = cfg
        self.rng = streams.cycles  # the pick-ups' draws: grasp choice and clearance noise
        self.scene: Scene = scene if scene is not None else collection_scene(cfg)
        self.robot = SimRobot(self.scene)
        self.scan_pose = self.scene.tcp_pose()  # the TCP pose the scene camera plans from
        self.camera = SceneCamera(self.scene, streams.calibration, streams.depth_noise)
        self.wrist = WristCamera(self.scene)
        self.tactile = TactileSensor(self.scene)
        self.world = SimWorld(self.robot, self.wrist, self.tactile)  # what the pick-up drives
        self.arrangement = 0  # the rack stands as built
        self.start_state = self.scene.initial_state  # what an intervention resets to

    def close(self) -> None:
        """Free the renderers."""
        self.camera.close()
        self.wrist.close()

    def __enter__(self) -> SimBundle:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def reset_scene(self) -> None:
        """What a person does at an intervention: everything back to the start (the rack as
        it is arranged now)."""
        self.robot.reset(self.start_state)
        self.robot.set_stiffness(STIFF)

    def stand_for(self, episode: int) -> None:
        """Re-stand the plates in the arrangement episode ``episode`` is collected from, if
        they stand otherwise (a reset of the scene; the plates settle before the next scan)."""
        index = arrangement_index(self.cfg, episode)
        if index == self.arrangement:
            return
        slots = arrangement(self.cfg, index)
        logger.info("episode %d: plates re-stood in slots %s", episode, slots)
        self.start_state = restand_plates(self.robot, slots)
        self.arrangement = index
        self.reset_scene()

    def query_for(self, episode: int, query: str | None = None) -> str:
        """What the planner is asked for in the pick-up that would make episode ``episode``,
        under the run's schedule (``query``: the run's own when None)."""
        query = self.cfg.query if query is None else query
        return scheduled_query(self.cfg.schedule, query, list(self.scene.objects.values()), episode)

    def restart(self, streams: CollectionStreams) -> None:
        """Start over on new streams from the scene's start state, as a new bundle would; the
        camera keeps its renderer and draws its errors from the new streams."""
        self.reset_scene()
        self.rng = streams.cycles
        self.camera.draw_errors(streams.calibration, streams.depth_noise)
