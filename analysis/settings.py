"""What a study asks for: the datasets, the policies, the sizes, seeds and rollouts.

Four studies share one engine. ``compare`` trains one head on PvP and on kinesthetic demos
across dataset sizes (the paper's comparison figure); ``noise`` trains both heads on PvP
demos collected with and without noise augmentation at one size (the paper's Table I);
``sizes`` trains one head on one given dataset across sizes (how far its demos carry);
``corrections`` sets N PvP demos plus k simulated corrections against N + k PvP demos.
Every setting that shapes a result is here and is stored with the report; an output folder
that holds a report made with other settings is refused.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pvp.errors import ConfigError
from pvp.policy.config import (
    DEFAULT_HEAD,
    HEADS,
    MODE_CHOICES,
    PRESETS,
    SEGMENTS,
    ChunkExecution,
    Preset,
    TrainConfig,
    preset,
)
from pvp.seeding import MAX_SEED

Study = Literal["compare", "noise", "sizes", "corrections"]
Source = Literal["pvp", "kinesthetic"]
MAX_SIZE = 100_000
MAX_SEEDS = 100
MAX_ROLLOUTS = 10_000


@dataclass(frozen=True)
class Scale:
    """A preset's default sweep scale (what ``--sizes``, ``--seeds``, ``--rollouts`` default to).

    Attributes:
        sizes: Training demos per policy.
        seeds: Training seeds per size and source.
        rollouts: Evaluation starts per policy.
    """

    sizes: tuple[int, ...]
    seeds: int
    rollouts: int


# The paper's sizes and seeds (3 models per cell). Its 8 rollouts per policy were a real
# robot's budget; a simulated rollout costs a second or two against minutes of training, and 50
# per policy give 150 per cell, more than the 97 that detect a 20-point gap around a 50 % rate
# with 80 % power (analysis.stats.rollouts_for_gap).
# ``quick`` is the first study a newcomer runs: the cpu policy at two sizes and one seed,
# within ten minutes on two cores. ``ci`` is the smallest sweep that still has two sizes and
# two seeds, so every statistic of the report is exercised.
DEFAULT_SCALES = {
    "ci": Scale((2, 4), 2, 2),
    "quick": Scale((8, 32), 1, 50),
    "cpu": Scale((8, 16, 32), 3, 50),
    "paper": Scale((8, 16, 32), 3, 50),
}


@dataclass(frozen=True)
class DataSpec:
    """One dataset of a study.

    Attributes:
        label: Its name in the report (``pvp``, ``kinesthetic``, ``pvp-noise``...).
        source: ``"pvp"`` or ``"kinesthetic"``.
        noise: Whether PvP collects it noise-augmented (kinesthetic demos never are).
        given: A file the user gave (used as it is, never extended); None: collected.
    """

    label: str
    source: Source
    noise: bool
    given: str | None = None


@dataclass(frozen=True)
class ArmSpec:
    """One kind of policy of a study: a head trained on one dataset.

    Attributes:
        label: Its name in the report.
        dataset: The label of its dataset.
        head: ``"gaussian"``, ``"gmm"`` or ``"flow"``.
    """

    label: str
    dataset: str
    head: str


@dataclass(frozen=True)
class StudySettings:
    """Everything a study's results depend on (the executor and worker count are not here).

    Attributes:
        study: ``"compare"``, ``"noise"`` or ``"sizes"``.
        task: The scene.
        datasets: The datasets, in report order.
        arms: The policies, in report order.
        sizes: Training demos per policy (nested subsets: the first N placed demos).
        seeds: Training seeds 0..seeds-1 per arm and size.
        rollouts: Evaluation starts, the same list for every policy.
        preset: The policy preset (network and training settings).
        horizon: Most policy steps per rollout.
        mode: How a mixture picks its mode at low noise.
        seed: Seeds the collection of every dataset and the list of starts.
        chunk: Actions per prediction of every policy (0: the preset's).
        component: Which of a chunked mixture's components each prediction acts on
            (:class:`pvp.policy.config.ChunkExecution`).
        corrections: Correction rollouts k on each base policy (``corrections`` only; 0
            elsewhere).
        segment: Which steps of a correction train (:data:`pvp.policy.config.SEGMENTS`).
    """

    study: Study
    task: str
    datasets: tuple[DataSpec, ...]
    arms: tuple[ArmSpec, ...]
    sizes: tuple[int, ...]
    seeds: int
    rollouts: int
    preset: str
    horizon: int = 100
    mode: str = "sample"
    seed: int = 0
    chunk: int = 0
    component: str = ChunkExecution().component
    corrections: int = 0
    segment: str = "expert"

    def __post_init__(self) -> None:
        check_sizes(self.sizes)
        _check_count("--seeds", self.seeds, MAX_SEEDS)
        _check_count("--rollouts", self.rollouts, MAX_ROLLOUTS)
        _check_count("--horizon", self.horizon, 10_000)
        if self.preset not in PRESETS:
            raise ConfigError(f"unknown --preset {self.preset!r}: valid are {', '.join(PRESETS)}")
        if self.mode not in MODE_CHOICES:
            raise ConfigError(f"unknown --mode {self.mode!r}: valid are {', '.join(MODE_CHOICES)}")
        if self.chunk:
            _check_count("--chunk", self.chunk, 64)
        ChunkExecution(component=self.component)  # refuses an unknown --component
        if self.segment not in SEGMENTS:
            raise ConfigError(
                f"unknown --segment {self.segment!r}: valid are {', '.join(SEGMENTS)}"
            )
        if self.study == "corrections":
            _check_count("--corrections", self.corrections, MAX_ROLLOUTS)
        seed = self.seed
        # The collections and starts take it as their seed: refused here, before a study starts.
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
            raise ConfigError(f"--seed must be an integer in [0, {MAX_SEED}], got {seed!r}")
        labels = {d.label for d in self.datasets}
        for arm in self.arms:
            if arm.head not in HEADS:
                raise ConfigError(f"unknown --policy {arm.head!r}: valid are {', '.join(HEADS)}")
            if arm.dataset not in labels:
                raise ConfigError(f"arm {arm.label!r} names no dataset of the study")

    @functools.cached_property
    def presets(self) -> Mapping[str, Preset]:
        """The preset with each arm's head, resolved once for the whole study."""
        return {head: preset(self.preset, head) for head in sorted({a.head for a in self.arms})}

    @property
    def training(self) -> TrainConfig:
        """The preset's training settings (every head shares them)."""
        return next(iter(self.presets.values())).train

    def dataset(self, label: str) -> DataSpec:
        """The dataset called ``label``."""
        return next(d for d in self.datasets if d.label == label)

    def to_json(self) -> dict[str, Any]:
        """Plain JSON data (tuples as lists); the correction settings only where they play a
        part, so the settings of the other studies read as they always have."""
        data = dataclasses.asdict(self) | {
            "datasets": [dataclasses.asdict(d) for d in self.datasets],
            "arms": [dataclasses.asdict(a) for a in self.arms],
            "sizes": list(self.sizes),
        }
        if self.study != "corrections":
            del data["corrections"], data["segment"]
        return data

    @staticmethod
    def from_json(data: Mapping[str, Any]) -> StudySettings:
        """Inverse of :meth:`to_json`; a setting the data does not hold takes its default (as
        the settings of a study without corrections hold none of theirs).

        Raises:
            ConfigError: A value is out of range.
            KeyError, TypeError: A field is missing, unknown, or of the wrong kind.
        """
        fields = dict(data)
        fields["datasets"] = tuple(DataSpec(**d) for d in data["datasets"])
        fields["arms"] = tuple(ArmSpec(**a) for a in data["arms"])
        fields["sizes"] = tuple(data["sizes"])
        return StudySettings(**fields)


def _check_count(name: str, value: Any, most: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= most:
        raise ConfigError(f"{name} must be an integer in [1, {most}], got {value!r}")


def check_sizes(sizes: tuple[int, ...]) -> None:
    """Sizes must be distinct positive integers, smallest first.

    Raises:
        ConfigError: Empty, non-positive, too large, repeated or out of order.
    """
    if not sizes:
        raise ConfigError("--sizes needs at least one size, e.g. --sizes 8,16,32")
    for n in sizes:
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_SIZE:
            raise ConfigError(f"--sizes must be positive integers, got {n!r}")
    repeated = sorted({n for n in sizes if sizes.count(n) > 1})
    if repeated:
        raise ConfigError(f"--sizes lists {repeated[0]} twice; give each size once")
    if list(sizes) != sorted(sizes):
        # The report's rows and charts follow this order; a sorted copy would hide a typo.
        ordered = ",".join(str(n) for n in sorted(sizes))
        raise ConfigError(f"--sizes must go from small to large: give --sizes {ordered}")


def parse_sizes(text: str) -> tuple[int, ...]:
    """``"8,16,32"`` -> ``(8, 16, 32)``, validated.

    Raises:
        ConfigError: A part is not an integer, or the sizes fail :func:`check_sizes`.
    """
    parts = [p.strip() for p in text.split(",")]
    sizes = []
    for part in parts:
        try:
            sizes.append(int(part))
        except ValueError:
            raise ConfigError(
                f"--sizes must be comma-separated positive integers such as 8,16,32, got {text!r}"
            ) from None
    check_sizes(tuple(sizes))
    return tuple(sizes)


def compare_settings(
    sizes: tuple[int, ...] | None = None,
    seeds: int | None = None,
    rollouts: int | None = None,
    head: str = DEFAULT_HEAD,
    preset: str = "cpu",
    pvp: str | None = None,
    kinesthetic: str | None = None,
    **rest: Any,
) -> StudySettings:
    """PvP (noise-augmented) against kinesthetic demos, one head, across sizes."""
    scale = _scale(preset)
    return StudySettings(
        study="compare",
        task="dishrack",
        datasets=(
            DataSpec("pvp", "pvp", True, pvp),
            DataSpec("kinesthetic", "kinesthetic", False, kinesthetic),
        ),
        arms=(ArmSpec("pvp", "pvp", head), ArmSpec("kinesthetic", "kinesthetic", head)),
        sizes=scale.sizes if sizes is None else tuple(sizes),
        seeds=scale.seeds if seeds is None else seeds,
        rollouts=scale.rollouts if rollouts is None else rollouts,
        preset=preset,
        **rest,
    )


# The paper used 20 or 30 rollouts per model for Table I; 50, as the comparison's presets do,
# give 150 per cell over three seeds.
NOISE_ROLLOUTS = 50


def noise_settings(
    demos: int = 128,
    seeds: int = 3,
    rollouts: int = NOISE_ROLLOUTS,
    preset: str = "cpu",
    **rest: Any,
) -> StudySettings:
    """Both heads on PvP demos with and without noise augmentation, at one size."""
    _scale(preset)
    arms = tuple(
        ArmSpec(f"{head} {'noise' if noise else 'plain'}", data, head)
        for head in ("gaussian", "gmm")
        for noise, data in ((False, "pvp-plain"), (True, "pvp-noise"))
    )
    return StudySettings(
        study="noise",
        task="dishrack",
        datasets=(
            DataSpec("pvp-plain", "pvp", False),
            DataSpec("pvp-noise", "pvp", True),
        ),
        arms=arms,
        sizes=(demos,),
        seeds=seeds,
        rollouts=rollouts,
        preset=preset,
        **rest,
    )


def sizes_settings(
    data: str,
    source: Source,
    task: str,
    noise: bool,
    sizes: tuple[int, ...],
    seeds: int,
    rollouts: int,
    head: str = DEFAULT_HEAD,
    preset: str = "cpu",
    **rest: Any,
) -> StudySettings:
    """One head on one given dataset across sizes; ``source``, ``task`` and ``noise`` are the
    file's own (:func:`analysis.data.check_given` holds the file to them)."""
    _scale(preset)
    label = Path(data).stem
    return StudySettings(
        study="sizes",
        task=task,
        datasets=(DataSpec(label, source, noise, data),),
        arms=(ArmSpec(label, label, head),),
        sizes=tuple(sizes),
        seeds=seeds,
        rollouts=rollouts,
        preset=preset,
        **rest,
    )


BASE_ARM = "pvp"
CORRECTED_ARM = "pvp + corrections"


def corrections_settings(
    demos: int = 32,
    corrections: int = 16,
    seeds: int = 3,
    rollouts: int = NOISE_ROLLOUTS,
    head: str = DEFAULT_HEAD,
    preset: str = "cpu",
    **rest: Any,
) -> StudySettings:
    """N noise-augmented PvP demos plus k simulated corrections of the N-demo policy, against
    N + k PvP demos: sizes N and N + k of the PvP arm, and the corrected arm at N + k."""
    _scale(preset)
    _check_count("--demos", demos, MAX_SIZE)
    _check_count("--corrections", corrections, MAX_ROLLOUTS)
    return StudySettings(
        study="corrections",
        task="dishrack",
        datasets=(DataSpec("pvp", "pvp", True),),
        arms=(ArmSpec(BASE_ARM, "pvp", head), ArmSpec(CORRECTED_ARM, "pvp", head)),
        sizes=(demos, demos + corrections),
        seeds=seeds,
        rollouts=rollouts,
        preset=preset,
        corrections=corrections,
        **rest,
    )


def _scale(preset: str) -> Scale:
    if preset not in DEFAULT_SCALES:
        raise ConfigError(f"unknown --preset {preset!r}: valid are {', '.join(PRESETS)}")
    return DEFAULT_SCALES[preset]
