"""Held-out starts for evaluation, drawn by the one start procedure PvP collects with.

Both kinds take the objects the collection query names ("plates" on the dish rack) in turn,
in scene order, as the round-robin collection schedule does (:mod:`pvp.collection.schedule`):
start ``i`` holds the ``(i mod n)``-th, so a list of ``k * n`` starts holds every object ``k``
times. A ``"rack"`` start picks that object up where it belongs in the task's default scene
(its own slot), with compliant closing and tactile regrasps, the grasp planner choosing among
the grasps on it alone, and carries it to a sampled clearance pose
(:func:`pvp.collection.start.pick_up`): the distribution PvP's demos, the simulated teacher's
demos and the rollouts all start from. A ``"table"`` start stands that plate on the plate
stand beside the rack, in the scene where it starts on the stand and its own slot is free
(:mod:`pvp.evaluation.kinds`), and picks it up from there by the same procedure. A pick-up
that fails (tactile regrasping gave up, the object slipped) is retried from a reset scene with
the next draw; that is a property of the start, not of the policy, and is not counted against
it (the start records how many draws it took).

The draws of start ``i``, attempt ``j``, the policy's seed at start ``i`` and the scene
camera's depth noise all come from the seed tree's evaluation branch
(:meth:`pvp.seeding.SeedTree.evaluation_start` and its neighbours), which no collection of any
seed draws from, so no evaluation start shares a random stream with any collected demo. Both
kinds draw start ``i`` from the same stream; the table starts' scenes share one depth-noise
stream, in the order of the starts. The camera is calibrated as the task's default collection
sees it. Every policy evaluated on the same ``(task, count, seed, query, kind)`` faces the same
starts: comparisons are paired.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from pvp.atomic import write_atomic
from pvp.collection.bundle import SimBundle
from pvp.collection.config import CollectionConfig
from pvp.collection.schedule import scheduled_query
from pvp.collection.start import PickUp, pick_up
from pvp.errors import ConfigError, DatasetError
from pvp.evaluation.kinds import TABLE_HOME, check_kind, start_scene
from pvp.evaluation.rollout import EvalStart
from pvp.grasping.query import select_objects
from pvp.seeding import SeedTree
from pvp.sim.config import SceneConfig

log = logging.getLogger(__name__)

MAX_ATTEMPTS = 10  # pick-up attempts per start before the scene is declared unusable


def _taken(bundle: SimBundle, held: str) -> tuple[str, ...]:
    """The targets the other placeable objects stand in."""
    out = []
    for name, obj in bundle.scene.objects.items():
        if obj.movable and name != held:
            target = bundle.world.where(name).target
            if target:
                out.append(target)
    return tuple(out)


def policy_seed(seed: int, index: int, branch: str = "evaluation") -> int:
    """The seed a policy is reset with at start ``index`` (its own mixture draws)."""
    return SeedTree(seed).starts(branch).policy_seed(index)


def _snapshot(
    bundle: SimBundle, picked: PickUp, index: int, seed: int, attempts: int, branch: str
) -> EvalStart:
    world = bundle.world
    scene = bundle.scene.config
    from_stand = scene.rack.table_plate == picked.object_name
    return EvalStart(
        index=index,
        seed=policy_seed(seed, index, branch),
        object_name=picked.object_name,
        home=TABLE_HOME if from_stand else picked.home,
        state=world.state(),
        target=world.target_pose(),
        taken=_taken(bundle, picked.object_name),
        scene=scene,
        attempts=attempts,
        goal=picked.object_goal.copy(),
    )


def draw_start(
    bundle: SimBundle, index: int, seed: int, query: str = "", branch: str = "evaluation"
) -> EvalStart:
    """Start ``index`` of the list seeded by ``seed`` (from a reset scene): the object the
    grasp planner chooses under ``query`` (the bundle's query when empty). :func:`make_starts`
    gives the name of one object, so the planner chooses among the grasps on it alone.
    ``branch`` is the seed tree's branch of starts (:meth:`pvp.seeding.SeedTree.starts`).

    Raises:
        DatasetError: No attempt picked an object up (the scene cannot be evaluated).
    """
    streams = SeedTree(seed).starts(branch)
    query = query or bundle.cfg.query
    for attempt in range(MAX_ATTEMPTS):
        bundle.reset_scene()
        picked = pick_up(bundle, query, streams.start(index, attempt))
        if isinstance(picked, PickUp):
            return _snapshot(bundle, picked, index, seed, attempt + 1, branch)
        log.info("start %d attempt %d: %s; drawing again", index, attempt, picked.reason)
    raise DatasetError(f"start {index}: nothing was picked up in {MAX_ATTEMPTS} tries")


class _TableBundles:
    """One bundle per plate on the stand, built when its first start is drawn.

    Every bundle sees the camera calibrated as the task's default collection does, and
    they share one depth-noise stream, drawn from in the order of the starts.
    """

    def __init__(self, cfg: CollectionConfig, seed: int, branch: str) -> None:
        self.cfg, self._seed, self._branch = cfg, seed, branch
        self._streams = SeedTree(seed).starts(branch).bundle(cfg.seed)
        self._built: dict[str, SimBundle] = {}
        self._stack = ExitStack()

    def for_plate(self, name: str) -> SimBundle:
        """The bundle of the scene where ``name`` starts on the stand."""
        if name not in self._built:
            calibration = SeedTree(self._seed).starts(self._branch).bundle(self.cfg.seed)
            calibration = calibration.calibration
            streams = dataclasses.replace(self._streams, calibration=calibration)
            rack = dataclasses.replace(self.cfg.scene.rack, table_plate=name)
            scene = dataclasses.replace(self.cfg.scene, rack=rack)
            cfg = dataclasses.replace(self.cfg, scene=scene)
            self._built[name] = self._stack.enter_context(SimBundle(cfg, streams))
        return self._built[name]

    def plates(self) -> list[str]:
        """The plates the query names, in the scene's order: they take the stand in turn."""
        first = self.cfg.scene.rack.plates[0].name
        objects = list(self.for_plate(first).scene.objects.values())
        return [o.name for o in select_objects(self.cfg.query, objects) if o.category == "plate"]

    def __enter__(self) -> _TableBundles:
        return self

    def __exit__(self, *exc) -> None:
        self._stack.close()


class StartSource:
    """Draws the starts of one list (``task``, ``seed``, ``query``, ``kind``) one at a time.

    Start ``i`` is the same whenever it is drawn, alone or in a list, in any order: its draws
    come from its own streams. The one shared stream, the table scenes' depth noise, is drawn
    in the order of the starts, so draw a table list in order. Use as a context manager (the
    bundles hold renderers).

    Raises:
        ConfigError: ``seed`` is negative, or ``kind`` is not a start the task has.
    """

    def __init__(
        self,
        task: str,
        seed: int = 0,
        query: str = "",
        kind: str = "rack",
        branch: str = "evaluation",
        scene: SceneConfig | None = None,
    ) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError(f"--seed must be a non-negative integer, got {seed!r}")
        check_kind(task, kind)
        self.streams = SeedTree(seed).starts(branch)
        self.task, self.seed, self.kind, self.branch = task, seed, kind, branch
        self.cfg = CollectionConfig(task=task, query=query, scene=scene)
        self._stack = ExitStack()
        self._rack: SimBundle | None = None
        self._table: _TableBundles | None = None
        self._plates: list[str] = []

    def draw(self, index: int) -> EvalStart:
        """Start ``index`` of the list."""
        if self.kind == "table":
            if self._table is None:
                tables = _TableBundles(self.cfg, self.seed, self.branch)
                self._table = self._stack.enter_context(tables)
                self._plates = self._table.plates()
            plate = self._plates[index % len(self._plates)]
            bundle = self._table.for_plate(plate)
            return draw_start(bundle, index, self.seed, plate, self.branch)
        if self._rack is None:
            streams = self.streams.bundle(self.cfg.seed)
            self._rack = self._stack.enter_context(SimBundle(self.cfg, streams))
        objects = list(self._rack.scene.objects.values())
        name = scheduled_query("round-robin", self.cfg.query, objects, index)
        return draw_start(self._rack, index, self.seed, name, self.branch)

    def close(self) -> None:
        """Free the bundles' renderers."""
        self._stack.close()

    def __enter__(self) -> StartSource:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def make_starts(
    task: str,
    count: int,
    seed: int = 0,
    on_start: Callable[[int], None] | None = None,
    query: str = "",
    kind: str = "rack",
    scene: SceneConfig | None = None,
) -> tuple[EvalStart, ...]:
    """``count`` starts, each holding an object up high, picked up as ``kind`` says.

    Args:
        task: The scene.
        count: Starts wanted.
        seed: Seed of the list.
        on_start: Called with the number of starts drawn so far.
        query: The objects the starts hold: the data's collection query (the task's
            default when empty), so starts follow the distribution demos start from. Start
            ``i`` holds the ``(i mod n)``-th of the ``n`` objects it names, in scene order.
        kind: ``"rack"``: picked up where it belongs, in the task's default scene;
            ``"table"``: picked up from the plate stand (dishrack only; plates only).
        scene: The scene to draw in instead of the task's default (the one a policy's data
            was recorded in); a table start puts the plate on that scene's stand.

    Raises:
        ConfigError: ``count`` is not a positive integer, ``seed`` is negative, or ``kind``
            is not a start the task has.
    """
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ConfigError(f"--rollouts must be a positive integer, got {count!r}")
    starts = []
    with StartSource(task, seed, query, kind, scene=scene) as source:
        for i in range(count):
            starts.append(source.draw(i))
            if on_start is not None:
                on_start(i + 1)
    return tuple(starts)


_FIELDS = (
    "index",
    "seed",
    "object_name",
    "home",
    "state",
    "target",
    "taken",
    "task",
    "kind",
    "attempts",
)


def _goal_or_nan(goal: np.ndarray | None) -> np.ndarray:
    return np.full((4, 4), np.nan) if goal is None else np.asarray(goal, dtype=np.float64)


def _goal_of(a: dict[str, np.ndarray], i: int) -> np.ndarray | None:
    """A stored start's goal (files written before goals were stored have none)."""
    goal = a.get("goal")
    if goal is None or not np.all(np.isfinite(goal[i])):
        return None
    return goal[i]


def _storable(start: EvalStart) -> EvalStart:
    """The start, if its scene is the one its task and kind imply (all a file stores)."""
    if start_scene(start.scene.task, start.kind, start.object_name) != start.scene:
        raise ConfigError(
            f"start {start.index} was drawn in a scene of its own; only starts drawn by "
            "make_starts can be stored"
        )
    return start


def save_starts(path: Path, starts: tuple[EvalStart, ...]) -> None:
    """Store starts as plain arrays (``.npz``, readable without pickle).

    Raises:
        ConfigError: A start's scene is not one :func:`make_starts` draws in.
        OutputError: The file cannot be written.
    """
    starts = tuple(_storable(s) for s in starts)
    arrays = {
        "index": np.array([s.index for s in starts], dtype=np.int64),
        "seed": np.array([s.seed for s in starts], dtype=np.int64),
        "object_name": np.array([s.object_name for s in starts], dtype=str),
        "home": np.array([s.home for s in starts], dtype=str),
        "state": np.stack([np.asarray(s.state, dtype=np.float64) for s in starts]),
        "target": np.stack([np.asarray(s.target, dtype=np.float64) for s in starts]),
        "taken": np.array([",".join(s.taken) for s in starts], dtype=str),
        "task": np.array([s.scene.task for s in starts], dtype=str),
        "kind": np.array([s.kind for s in starts], dtype=str),
        "attempts": np.array([s.attempts for s in starts], dtype=np.int64),
        # NaN where a start does not know where its object stood.
        "goal": np.stack([_goal_or_nan(s.goal) for s in starts]),
    }
    write_atomic(Path(path), lambda tmp: np.savez(tmp, **arrays), suffix=".tmp.npz")


def load_starts(path: Path) -> tuple[EvalStart, ...]:
    """Starts written by :func:`save_starts`, each with the scene it was drawn in.

    Raises:
        DatasetError: The file is missing or not a starts file.
    """
    try:
        with np.load(Path(path), allow_pickle=False) as f:
            a = {k: f[k] for k in _FIELDS}
            if "goal" in f:
                a["goal"] = f["goal"]
        scenes = [
            start_scene(str(task), str(kind), str(name))
            for task, kind, name in zip(a["task"], a["kind"], a["object_name"], strict=True)
        ]
    except (OSError, KeyError, ValueError) as exc:
        raise DatasetError(f"{path} is not a file of evaluation starts ({exc})") from None
    return tuple(
        EvalStart(
            index=int(a["index"][i]),
            seed=int(a["seed"][i]),
            object_name=str(a["object_name"][i]),
            home=str(a["home"][i]),
            state=a["state"][i],
            target=a["target"][i],
            taken=tuple(t for t in str(a["taken"][i]).split(",") if t),
            scene=scenes[i],
            attempts=int(a["attempts"][i]),
            goal=_goal_of(a, i),
        )
        for i in range(len(a["index"]))
    )
