"""Every random stream of a run, derived from the run's one seed.

The seed is the root of a tree of :class:`numpy.random.SeedSequence` s. Each consumer has its
own named branch, and a branch that depends on where a run stands (a resumed collection) has
that position in its key::

    seed
    |-- 0 collection, at (episodes, interventions) already in the file, then the chunk
    |     |-- 0 cycles: grasp choice, clearance noise, place-pose noise
    |     `-- 1 depth noise: the scene camera's noise, drawn per capture
    |-- 1 camera calibration: drawn once, the same after every resume
    |-- 2 teaching, at (episodes, interventions) already in the file, then the chunk
    |     |-- 0 starts: the pick-up's grasp choice and clearance noise
    |     |-- 1 depth noise: the scene camera's noise while starts are picked up
    |     `-- 2 the simulated teacher's choices
    |-- 3 policy training
    |     |-- 0 batches: which samples, and their augmentation
    |     `-- 1 weights: the network's initial weights
    |-- 4 evaluation
    |     |-- 0 starts, at (index, attempt): the pick-up's grasp choice and clearance noise
    |     |-- 1 policy seeds, at (index): the policy's own draws in that rollout
    |     |-- 2 depth noise: the scene camera's noise while the starts are drawn
    |     `-- 3 the bundle's own cycles (drawing starts does not use them)
    |-- 5 rack arrangement, at (index): the slots the plates are re-stood in, the index-th
    |     time a run shuffles them (the same for a resumed or a split run)
    `-- 6 corrections: as evaluation (0-3), for the starts a policy is corrected from
          `-- 4 the simulated corrector's choices, at (index)

A branch is ``SeedSequence(seed, spawn_key=(branch, *position))``, and SeedSequence hashes
the seed together with the whole key into the generator's state. Two keys that differ are two
different streams, whatever the seeds: an evaluation (key ``(4, ...)``) of any seed never
draws from a stream that a collection (key ``(0, ...)``) of any seed draws from,
short of a collision of 128-bit hashes. A resumed collection continues from fresh streams
keyed by how far the file got, not by replaying the first run's.

The branch numbers are part of every dataset's provenance: renumbering one changes every run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pvp.errors import ConfigError

BRANCHES = {
    "collection": 0,
    "camera_calibration": 1,
    "teaching": 2,
    "policy_training": 3,
    "evaluation": 4,
    "rack_arrangement": 5,
    "correction": 6,
}
START_BRANCHES = ("evaluation", "correction")  # the branches held-out starts are drawn from
_CYCLES, _DEPTH_NOISE = 0, 1
_TEACH_STARTS, _TEACH_DEPTH_NOISE, _TEACHER = 0, 1, 2
_BATCHES, _WEIGHTS = 0, 1
_STARTS, _POLICY_SEEDS, _EVAL_DEPTH_NOISE, _EVAL_CYCLES, _CORRECTOR = 0, 1, 2, 3, 4
MAX_SEED = 2**32 - 1  # what every consumer takes: numpy's legacy seeds and torch's alike


def check_seed(seed: int) -> int:
    """A run's seed, an integer in [0, MAX_SEED].

    Raises:
        ConfigError: It is not (the message gives the range).
    """
    if (
        isinstance(seed, bool)
        or not isinstance(seed, (int, np.integer))
        or not 0 <= seed <= MAX_SEED
    ):
        raise ConfigError(f"seed must be an integer in [0, {MAX_SEED}], got {seed!r}")
    return int(seed)


def _check_count(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ConfigError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class CollectionStreams:
    """The generators a :class:`~pvp.collection.bundle.SimBundle` and its PvP cycles draw from.

    Attributes:
        cycles: Grasp choice, clearance noise and place-pose noise, cycle after cycle.
        depth_noise: The scene camera's per-capture depth noise.
        calibration: The scene camera's calibration error (drawn once).
    """

    cycles: np.random.Generator
    depth_noise: np.random.Generator
    calibration: np.random.Generator


@dataclass(frozen=True)
class TeachingStreams:
    """The generators a teaching run draws from.

    Attributes:
        pick_up: The bundle's streams for the starts (the same pick-up PvP collects with).
        teacher: The simulated teacher's own choices.
    """

    pick_up: CollectionStreams
    teacher: np.random.Generator


class SeedTree:
    """The streams of one run, all derived from its seed (see the module docstring).

    Args:
        seed: The run's seed, an integer in [0, MAX_SEED].

    Raises:
        ConfigError: The seed is not an integer in [0, MAX_SEED].
    """

    def __init__(self, seed: int) -> None:
        self._seed = check_seed(seed)

    @property
    def seed(self) -> int:
        """The run's seed."""
        return self._seed

    def sequence(self, branch: str, *position: int) -> np.random.SeedSequence:
        """The SeedSequence of a branch (one of :data:`BRANCHES`) at a position in it."""
        if branch not in BRANCHES:
            raise ConfigError(f"unknown stream {branch!r}: the streams are {', '.join(BRANCHES)}")
        key = (BRANCHES[branch], *(_check_count("position", p) for p in position))
        return np.random.SeedSequence(self._seed, spawn_key=key)

    def _generator(self, branch: str, *position: int) -> np.random.Generator:
        return np.random.default_rng(self.sequence(branch, *position))

    def collection(
        self, episodes: int = 0, interventions: int = 0, chunk: int = 0
    ) -> CollectionStreams:
        """The streams of chunk ``chunk`` of a collection run that started with ``episodes``
        and ``interventions`` already in its file (0, 0 for a new file). A run is cut into
        chunks of episodes that workers collect independently (``pvp.collection.chunks``)."""
        at = (episodes, interventions, chunk)
        return CollectionStreams(
            cycles=self._generator("collection", *at, _CYCLES),
            depth_noise=self._generator("collection", *at, _DEPTH_NOISE),
            calibration=self.camera_calibration(),
        )

    def camera_calibration(self) -> np.random.Generator:
        """The scene camera's calibration error: the same for every run with this seed."""
        return self._generator("camera_calibration")

    def teaching(
        self, episodes: int = 0, interventions: int = 0, chunk: int = 0
    ) -> TeachingStreams:
        """Teaching starts and the simulated teacher, for chunk ``chunk`` of a run on a file
        that held ``episodes`` demos and ``interventions`` discarded attempts when it began."""
        at = (episodes, interventions, chunk)
        return TeachingStreams(
            pick_up=CollectionStreams(
                cycles=self._generator("teaching", *at, _TEACH_STARTS),
                depth_noise=self._generator("teaching", *at, _TEACH_DEPTH_NOISE),
                calibration=self.camera_calibration(),
            ),
            teacher=self._generator("teaching", *at, _TEACHER),
        )

    def rack_arrangement(self, index: int) -> np.random.Generator:
        """The draws of the ``index``-th re-standing of the rack's plates (from 1)."""
        return self._generator("rack_arrangement", index)

    def policy_batches(self) -> np.random.Generator:
        """Policy training: which samples each batch takes, and their augmentation."""
        return self._generator("policy_training", _BATCHES)

    def policy_weights_seed(self) -> int:
        """Policy training: the seed of the network's initial weights (torch takes an int)."""
        return int(self.sequence("policy_training", _WEIGHTS).generate_state(1)[0])

    def starts(self, branch: str = "evaluation") -> StartStreams:
        """The streams of the held-out starts of ``branch``: ``"evaluation"`` (what policies
        are judged on) or ``"correction"`` (what policies are corrected from).

        Raises:
            ConfigError: ``branch`` is neither.
        """
        if branch not in START_BRANCHES:
            raise ConfigError(f"unknown start branch {branch!r}: valid are {START_BRANCHES}")
        return StartStreams(self, branch)

    def evaluation_start(self, index: int, attempt: int) -> np.random.Generator:
        """The draws of evaluation start ``index``, pick-up attempt ``attempt``."""
        return self.starts().start(index, attempt)

    def evaluation_policy_seed(self, index: int) -> int:
        """The seed a policy's own draws take at evaluation start ``index``."""
        return self.starts().policy_seed(index)

    def evaluation_streams(self, camera_seed: int) -> CollectionStreams:
        """The bundle's streams while evaluation starts are drawn: its own depth noise and
        cycles, and the calibration of the camera collections with ``camera_seed`` see."""
        return self.starts().bundle(camera_seed)


class StartStreams:
    """The streams of one branch of held-out starts (see :meth:`SeedTree.starts`)."""

    def __init__(self, tree: SeedTree, branch: str) -> None:
        self.tree, self.branch = tree, branch

    def start(self, index: int, attempt: int) -> np.random.Generator:
        """The draws of start ``index``, pick-up attempt ``attempt``."""
        return self.tree._generator(self.branch, _STARTS, index, attempt)

    def policy_seed(self, index: int) -> int:
        """The seed a policy's own draws take at start ``index``."""
        return int(self.tree.sequence(self.branch, _POLICY_SEEDS, index).generate_state(1)[0])

    def bundle(self, camera_seed: int) -> CollectionStreams:
        """The bundle's streams while the starts are drawn: its own depth noise and
        cycles, and the calibration of the camera collections with ``camera_seed`` see."""
        return CollectionStreams(
            cycles=self.tree._generator(self.branch, _EVAL_CYCLES),
            depth_noise=self.tree._generator(self.branch, _EVAL_DEPTH_NOISE),
            calibration=SeedTree(camera_seed).camera_calibration(),
        )

    def corrector(self, index: int) -> np.random.Generator:
        """The simulated corrector's choices at start ``index``."""
        return self.tree._generator(self.branch, _CORRECTOR, index)
