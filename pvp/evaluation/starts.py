"""Held-out starts for evaluation, drawn by the one start procedure PvP collects with.

Start ``i`` picks up whichever object the grasp planner chooses under the collection query
("plates" on the dish rack), with compliant closing and tactile regrasps, and carries it to a
sampled clearance pose (:func:`pvp.collection.start.pick_up`): the distribution PvP's demos,
the simulated teacher's demos and the rollouts all start from. A pick-up that fails (tactile
regrasping gave up, the object slipped) is retried from a reset scene with the next draw;
that is a property of the start, not of the policy, and is not counted against it.

The draws of start ``i``, attempt ``j``, the policy's seed at start ``i`` and the scene
camera's depth noise all come from the seed tree's evaluation branch
(:meth:`pvp.seeding.SeedTree.evaluation_start` and its neighbours), which no collection of any
seed draws from, so no evaluation start shares a random stream with any collected demo. The
camera is calibrated as the task's default collection sees it. Every policy evaluated on the
same ``(task, count, seed)`` faces the same starts: comparisons are paired.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from pvp.actions import controller_target
from pvp.collection.config import CollectionConfig
from pvp.collection.cycle import Collector
from pvp.collection.start import PickUp, pick_up
from pvp.errors import ConfigError, DatasetError, OutputError
from pvp.evaluation.rollout import EvalStart
from pvp.placement import placement_status
from pvp.seeding import SeedTree

log = logging.getLogger(__name__)

MAX_ATTEMPTS = 10  # pick-up attempts per start before the scene is declared unusable


def _taken(collector: Collector, held: str) -> tuple[str, ...]:
    """The targets the other placeable objects stand in."""
    scene = collector.scene
    out = []
    for name, obj in scene.objects.items():
        if obj.movable and name != held:
            target = placement_status(scene, name).target
            if target:
                out.append(target)
    return tuple(out)


def policy_seed(seed: int, index: int) -> int:
    """The seed a policy is reset with at start ``index`` (its own mixture draws)."""
    return SeedTree(seed).evaluation_policy_seed(index)


def _snapshot(collector: Collector, picked: PickUp, index: int, seed: int) -> EvalStart:
    robot = collector.robot
    return EvalStart(
        index=index,
        seed=policy_seed(seed, index),
        object_name=picked.object_name,
        home=picked.home,
        state=robot.scene.get_state(),
        target=controller_target(robot),
        taken=_taken(collector, picked.object_name),
    )


def draw_start(collector: Collector, index: int, seed: int) -> EvalStart:
    """Start ``index`` of the list seeded by ``seed`` (from a reset scene): the object the
    grasp planner chooses under the collector's query, as in collection.

    Raises:
        DatasetError: No attempt picked an object up (the scene cannot be evaluated).
    """
    tree = SeedTree(seed)
    query = collector.cfg.query
    for attempt in range(MAX_ATTEMPTS):
        collector.reset_scene()
        picked = pick_up(collector, query, tree.evaluation_start(index, attempt))
        if isinstance(picked, PickUp):
            return _snapshot(collector, picked, index, seed)
        log.info("start %d attempt %d: %s; drawing again", index, attempt, picked.reason)
    raise DatasetError(f"start {index}: nothing was picked up in {MAX_ATTEMPTS} tries")


def make_starts(
    task: str,
    count: int,
    seed: int = 0,
    on_start: Callable[[int], None] | None = None,
    query: str = "",
) -> tuple[EvalStart, ...]:
    """``count`` starts of the task's default scene, each holding an object up high.

    Args:
        task: The scene.
        count: Starts wanted.
        seed: Seed of the list.
        on_start: Called with the number of starts drawn so far.
        query: The objects the planner chooses from: the data's collection query (the
            task's default when empty), so starts follow the distribution demos start from.

    Raises:
        ConfigError: ``count`` is not a positive integer or ``seed`` is negative.
    """
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ConfigError(f"--rollouts must be a positive integer, got {count!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"--seed must be a non-negative integer, got {seed!r}")
    starts = []
    cfg = CollectionConfig(task=task, query=query)
    with Collector(cfg, SeedTree(seed).evaluation_streams(cfg.seed)) as collector:
        for i in range(count):
            starts.append(draw_start(collector, i, seed))
            if on_start is not None:
                on_start(i + 1)
    return tuple(starts)


_FIELDS = ("index", "seed", "object_name", "home", "state", "target", "taken")


def save_starts(path: Path, starts: tuple[EvalStart, ...]) -> None:
    """Store starts as plain arrays (``.npz``, readable without pickle)."""
    arrays = {
        "index": np.array([s.index for s in starts], dtype=np.int64),
        "seed": np.array([s.seed for s in starts], dtype=np.int64),
        "object_name": np.array([s.object_name for s in starts], dtype=str),
        "home": np.array([s.home for s in starts], dtype=str),
        "state": np.stack([np.asarray(s.state, dtype=np.float64) for s in starts]),
        "target": np.stack([np.asarray(s.target, dtype=np.float64) for s in starts]),
        "taken": np.array([",".join(s.taken) for s in starts], dtype=str),
    }
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp.npz")
    try:
        np.savez(tmp, **arrays)
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None


def load_starts(path: Path) -> tuple[EvalStart, ...]:
    """Starts written by :func:`save_starts`.

    Raises:
        DatasetError: The file is missing or not a starts file.
    """
    try:
        with np.load(Path(path), allow_pickle=False) as f:
            a = {k: f[k] for k in _FIELDS}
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
        )
        for i in range(len(a["index"]))
    )
