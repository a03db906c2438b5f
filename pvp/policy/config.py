"""Typed settings of a placing policy and of its training; the presets are named here.

A preset fixes the network (what a checkpoint's weights mean); the training settings may vary
per run. ``paper`` is the paper's architecture (ResNet18 on four stacked 128x128 frames);
``cpu`` is a small convolutional encoder on 64x64 frames predicting chunks of 8 actions,
which trains in about a minute on one core; ``quick`` is the same policy, for the smallest
study that still places plates (its scale is the study's, in :mod:`analysis.settings`);
``ci`` is the same shape again, tiny, for tests of the whole pipeline.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any, Literal

from pvp.errors import ConfigError

HeadKind = Literal["gaussian", "gmm", "flow"]
EncoderKind = Literal["conv", "resnet18"]
PresetName = Literal["ci", "quick", "cpu", "paper"]
HEADS: tuple[str, ...] = ("gaussian", "gmm", "flow")
MIXTURE_HEADS: tuple[str, ...] = ("gaussian", "gmm")  # heads with a likelihood
# Flow matching is the head that met the placing targets on held-out data (docs/policy.md).
DEFAULT_HEAD: HeadKind = "flow"

ENCODERS: tuple[str, ...] = ("conv", "resnet18")
PRESETS: tuple[str, ...] = ("ci", "quick", "cpu", "paper")
ModeChoice = Literal["sample", "likeliest"]  # how a mixture picks its mode at low noise
MODE_CHOICES: tuple[str, ...] = ("sample", "likeliest")
Precision = Literal["float32", "bfloat16"]
PRECISIONS: tuple[str, ...] = ("float32", "bfloat16")
Schedule = Literal["constant", "cosine"]
SCHEDULES: tuple[str, ...] = ("constant", "cosine")
GripperKind = Literal["continuous", "binary"]  # the gripper channel: one more dimension, or a class
GRIPPER_KINDS: tuple[str, ...] = ("continuous", "binary")
ChunkingKind = Literal["ensemble", "receding"]
CHUNKINGS: tuple[str, ...] = ("ensemble", "receding")
Segment = Literal["expert", "all"]  # which steps of a correction train: the corrector's or all
SEGMENTS: tuple[str, ...] = ("expert", "all")
ComponentChoice = Literal["drawn", "nearest", "first", "mean"]  # a mixture's chunk per prediction
COMPONENT_CHOICES: tuple[str, ...] = ("drawn", "nearest", "first", "mean")


def _check_int(name: str, value: Any, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")


def _check_float(name: str, value: Any, lo: float, hi: float) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not ok or not (math.isfinite(value) and lo <= value <= hi):
        raise ConfigError(f"{name} must be a number in [{lo}, {hi}], got {value!r}")


def loss_name(head: str) -> str:
    """What a head's training loss is, in words: a likelihood head's is a negative
    log-likelihood, the flow head's a squared velocity error."""
    return "NLL" if head in MIXTURE_HEADS else "flow loss"


@dataclass(frozen=True)
class NetworkConfig:
    """The policy network: image encoder, MLP and action head.

    Attributes:
        encoder: ``"conv"`` (small CNN) or ``"resnet18"`` (the paper's backbone).
        image_size: Side of the square frames the network sees (stored frames are resized).
        frames: Frames stacked on the channel axis, oldest first (the paper's 4).
        conv_channels: Channels of the small CNN's four layers (``encoder="conv"``).
        conv_strides: Their strides (the first layer's kernel is 5x5, the others' 3x3).
        keypoints: Spatial-softmax keypoints on the last feature map (2 features each).
        keypoint_norm: Standardise each sample's keypoint features (layer normalisation
            without gains): at initialisation the soft-argmax positions all sit near the
            map's centre and differ little between images, and standardising them lets the
            MLP read those differences from the first steps.
        mlp: Hidden widths of the MLP between encoder and head.
        head: ``"gaussian"`` (unimodal), ``"gmm"`` (mixture of ``modes`` Gaussians) or
            ``"flow"`` (a flow-matching denoiser of the action chunk).
        modes: Mixture components (the paper's 5); 1 for the Gaussian and flow heads.
        min_std: Lower bound of every predicted standard deviation (normalised units).
        action_dim: Action size: translation (3), rotation vector (3), gripper (1).
        chunk: Actions K predicted from one observation, the next K steps' (1: one step).
            A mixture chooses one component for the whole chunk.
        gripper: ``"continuous"``: the gripper command is one more dimension of the head's
            actions; ``"binary"``: the head models the motion alone and a separate logistic
            output gives, per step of the chunk, the probability that the gripper stays
            closed (trained by cross-entropy, acted on as that probability, so ensembling
            averages probabilities and the hand opens once they fall below one half).
        flow_width: Hidden width of the flow head's velocity network.
        flow_steps: Euler steps that integrate the flow at rollout time.
    """

    encoder: EncoderKind = "conv"
    image_size: int = 64
    frames: int = 4
    conv_channels: tuple[int, int, int, int] = (32, 32, 64, 64)
    conv_strides: tuple[int, int, int, int] = (2, 2, 2, 1)
    keypoints: int = 32
    keypoint_norm: bool = False
    mlp: tuple[int, ...] = (256, 256)
    head: HeadKind = "gmm"
    modes: int = 5
    min_std: float = 0.05
    action_dim: int = 7
    chunk: int = 1
    gripper: GripperKind = "continuous"
    flow_width: int = 256
    flow_steps: int = 10

    def __post_init__(self) -> None:
        if self.encoder not in ENCODERS:
            raise ConfigError(f"unknown encoder {self.encoder!r}: valid are {', '.join(ENCODERS)}")
        if self.head not in HEADS:
            raise ConfigError(f"unknown policy {self.head!r}: valid are {', '.join(HEADS)}")
        _check_int("image_size", self.image_size, 16, 256)
        _check_int("frames", self.frames, 1, 8)
        _check_int("keypoints", self.keypoints, 1, 512)
        _check_int("modes", self.modes, 1, 16)
        _check_int("action_dim", self.action_dim, 1, 32)
        if self.gripper not in GRIPPER_KINDS:
            valid = ", ".join(GRIPPER_KINDS)
            raise ConfigError(f"unknown gripper channel {self.gripper!r}: valid are {valid}")
        if self.gripper == "binary" and self.action_dim < 2:
            raise ConfigError("a binary gripper channel needs at least one motion dimension")
        _check_float("min_std", self.min_std, 1e-6, 1.0)
        _check_int("chunk", self.chunk, 1, 64)
        _check_int("flow_width", self.flow_width, 1, 8192)
        _check_int("flow_steps", self.flow_steps, 1, 16)
        if len(self.conv_channels) != 4 or any(c < 1 for c in self.conv_channels):
            raise ConfigError("conv_channels must be four positive integers")
        if len(self.conv_strides) != 4 or any(not 1 <= v <= 4 for v in self.conv_strides):
            raise ConfigError("conv_strides must be four integers in [1, 4]")
        if not self.mlp or any(w < 1 for w in self.mlp):
            raise ConfigError("mlp must list at least one positive width")
        if self.head in ("gaussian", "flow") and self.modes != 1:
            object.__setattr__(self, "modes", 1)
        object.__setattr__(self, "conv_channels", tuple(self.conv_channels))
        object.__setattr__(self, "conv_strides", tuple(self.conv_strides))
        object.__setattr__(self, "mlp", tuple(self.mlp))

    @property
    def motion_dim(self) -> int:
        """Dimensions per step that the head itself models (all but a binary gripper's)."""
        return self.action_dim - 1 if self.gripper == "binary" else self.action_dim


@dataclass(frozen=True)
class ChunkExecution:
    """How a rollout executes a policy's chunks of K actions (nothing to choose at K = 1).

    Attributes:
        kind: ``"ensemble"``: predict at every step and act on the weighted mean of the K
            predictions that cover the step (ACT's temporal ensembling: the prediction made
            ``i`` steps ago weighs ``exp(decay * i)`` against the newest one's 1, so the
            older, committed ones count a little more); ``"receding"``: execute the first
            ``execute`` actions of a chunk, then predict again.
        decay: Ensembling's weight rate (ACT's m).
        execute: Actions of a chunk executed before predicting again (receding only; 0 or
            more than K: the whole chunk).
        component: Which component a mixture's new prediction takes (the Gaussian and the
            flow head have nothing to choose). ``"drawn"``: each prediction's own, by
            ``--mode``; ``"nearest"``: the first prediction's by ``--mode``, then the
            component whose chunk is nearest (squared distance in normalised units) the plan
            already committed for the coming steps (the ensemble of the earlier chunks, or
            the unexecuted rest of a receding chunk), so that chunks of different modes are
            not averaged into an action neither mode takes; ``"first"``: the first
            prediction's component index for the whole rollout; ``"mean"``: no component,
            the mixture's mean (its components' means weighted by their weights).
    """

    kind: ChunkingKind = "ensemble"
    decay: float = 0.01
    execute: int = 0
    component: ComponentChoice = "drawn"  # chosen on seed 0's starts: docs/policy.md

    def __post_init__(self) -> None:
        if self.kind not in CHUNKINGS:
            raise ConfigError(f"unknown --chunking {self.kind!r}: valid are {', '.join(CHUNKINGS)}")
        _check_float("decay", self.decay, 0.0, 10.0)
        _check_int("--execute", self.execute, 0, 64)
        if self.component not in COMPONENT_CHOICES:
            raise ConfigError(
                f"unknown --component {self.component!r}: valid are {', '.join(COMPONENT_CHOICES)}"
            )


@dataclass(frozen=True)
class TrainConfig:
    """How one policy is trained (AdamW; weight decay on conv and linear weights only).

    Attributes:
        steps: Gradient steps.
        batch_size: Samples per step.
        lr: Learning rate (the paper's 1e-4).
        weight_decay: AdamW decay on convolution and linear weights (the paper's 0.1).
        shift: Random-shift augmentation: frames are padded by this many pixels (edge
            replicated) and cropped back at a random offset, the same for the four frames of a
            sample (DrQ's augmentation); 0 turns it off.
        val_demos: Demos after the training ones held out for the validation loss.
        eval_every: Steps between validation losses (and progress updates).
        checkpoint_every: Steps between checkpoints (one is always written at the end).
        threads: Torch CPU threads (fixed per run: results may differ with the thread count).
        seed: Seeds the initial weights, the batches and the augmentation.
        precision: ``"bfloat16"`` runs the training step's forward pass under bfloat16
            autocast (weights, gradients and the optimizer stay float32; about 1.7 times
            the samples a second on a CPU with AVX-512 BF16); validation and rollouts run in
            float32 either way.
        schedule: ``"constant"`` learning rate, or ``"cosine"``: a linear warm-up over
            ``warmup`` steps, then a cosine decay to ``lr * min_lr_ratio`` at ``steps``.
        warmup: Warm-up steps of the cosine schedule.
        min_lr_ratio: Where the cosine schedule ends, as a fraction of ``lr``.
        steps_sized_for: The training demos ``steps`` is sized for (0: any number). A run on
            more demos takes proportionally more steps, ``ceil(steps * demos /
            steps_sized_for)`` (the schedule stretched to them), so that each demo is seen
            about as often; :func:`steps_for_demos` resolves it.
    """

    steps: int = 3000
    batch_size: int = 64
    lr: float = 1e-4
    weight_decay: float = 0.1
    shift: int = 4
    val_demos: int = 4
    eval_every: int = 100
    checkpoint_every: int = 500
    threads: int = 1
    seed: int = 0
    precision: Precision = "float32"
    schedule: Schedule = "constant"
    warmup: int = 0
    min_lr_ratio: float = 0.0
    steps_sized_for: int = 0

    def __post_init__(self) -> None:
        if self.precision not in PRECISIONS:
            raise ConfigError(
                f"unknown precision {self.precision!r}: valid are {', '.join(PRECISIONS)}"
            )
        if self.schedule not in SCHEDULES:
            raise ConfigError(
                f"unknown schedule {self.schedule!r}: valid are {', '.join(SCHEDULES)}"
            )
        _check_int("warmup", self.warmup, 0, 10_000_000)
        _check_float("min_lr_ratio", self.min_lr_ratio, 0.0, 1.0)
        _check_int("steps", self.steps, 1, 10_000_000)
        _check_int("steps_sized_for", self.steps_sized_for, 0, 10_000_000)
        _check_int("batch_size", self.batch_size, 1, 4096)
        _check_float("lr", self.lr, 1e-7, 1.0)
        _check_float("weight_decay", self.weight_decay, 0.0, 10.0)
        _check_int("shift", self.shift, 0, 32)
        _check_int("val_demos", self.val_demos, 0, 10_000)
        _check_int("eval_every", self.eval_every, 1, 10_000_000)
        _check_int("checkpoint_every", self.checkpoint_every, 1, 10_000_000)
        _check_int("threads", self.threads, 1, 256)
        _check_int("seed", self.seed, 0, 2**32 - 1)
        if self.checkpoint_every % self.eval_every:
            raise ConfigError(
                f"checkpoint_every ({self.checkpoint_every}) must be a multiple of eval_every "
                f"({self.eval_every}): checkpoints keep the loss history whole"
            )


@dataclass(frozen=True)
class Preset:
    """A named network plus its default training settings.

    Attributes:
        name: ``"ci"``, ``"cpu"`` or ``"paper"``.
        network: The architecture (the head is chosen per run).
        train: Default training settings.
    """

    name: str
    network: NetworkConfig
    train: TrainConfig = field(default_factory=TrainConfig)


def steps_for_demos(cfg: TrainConfig, demos: int) -> TrainConfig:
    """``cfg`` with the step count of a run on ``demos`` training demos, the rule resolved
    (``steps_sized_for`` 0), so resolving again changes nothing."""
    if not cfg.steps_sized_for:
        return cfg
    steps = max(cfg.steps, math.ceil(cfg.steps * demos / cfg.steps_sized_for))
    return dataclasses.replace(cfg, steps=steps, steps_sized_for=0)


def learning_rate(cfg: TrainConfig, step: int) -> float:
    """The learning rate of gradient step ``step`` (0-based): a function of the step alone,
    so a resumed run follows the schedule an uninterrupted one does."""
    if cfg.schedule == "constant":
        return cfg.lr
    if step < cfg.warmup:
        return cfg.lr * (step + 1) / cfg.warmup
    span = max(cfg.steps - cfg.warmup, 1)
    progress = min((step - cfg.warmup) / span, 1.0)
    floor = cfg.lr * cfg.min_lr_ratio
    return floor + (cfg.lr - floor) * 0.5 * (1.0 + math.cos(math.pi * progress))


def preset(name: str, head: str = DEFAULT_HEAD) -> Preset:
    """The named preset with the chosen head.

    Raises:
        ConfigError: Unknown preset or head.
    """
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}: valid presets are {', '.join(PRESETS)}")
    if head not in HEADS:
        raise ConfigError(f"unknown policy {head!r}: valid policies are {', '.join(HEADS)}")
    if name == "paper":
        net = NetworkConfig(encoder="resnet18", image_size=128, mlp=(1024, 1024), head=head)
        return Preset(name, net, TrainConfig(steps=20_000, batch_size=32, threads=2))
    if name == "ci":
        net = NetworkConfig(
            image_size=32,
            conv_channels=(8, 8, 16, 16),
            conv_strides=(2, 1, 2, 1),  # 32 px frames keep an 8x8 map for the keypoints
            keypoints=8,
            keypoint_norm=True,
            mlp=(32,),
            chunk=4,
        )
        net = dataclasses.replace(net, head=head)
        train = TrainConfig(steps=40, batch_size=16, eval_every=10, checkpoint_every=20, shift=2)
        return Preset(name, net, train)
    # cpu and quick share the network and its training; only their studies' scale differs.
    train = FLOW_CPU_TRAINING if head == "flow" else CPU_TRAINING
    return Preset(name, NetworkConfig(head=head, chunk=8, keypoint_norm=True), train)


# Measured on noise-augmented PvP demos (benchmarks/train_speed.py): bfloat16 autocast and a
# cosine schedule reach in 1500 steps what a constant 1e-3 in float32 reaches in 3000. 1500
# steps leave 128 demos under-trained (docs/policy.md): past 64 demos the steps grow with them.
CPU_TRAINING = TrainConfig(
    steps=1500,
    lr=2e-3,
    precision="bfloat16",
    schedule="cosine",
    warmup=50,
    steps_sized_for=64,
)

# The flow head keeps gaining on 128 demos until each demo is seen as often as at 32: 6000
# steps placed 129 of 150 where 3000 placed 122 (docs/policy.md).
FLOW_CPU_TRAINING = dataclasses.replace(CPU_TRAINING, steps_sized_for=32)


def to_json_dict(value: Any) -> dict[str, Any]:
    """A config dataclass as plain JSON data."""
    return json.loads(json.dumps(dataclasses.asdict(value)))


def network_from_json(data: dict[str, Any]) -> NetworkConfig:
    """Rebuild a :class:`NetworkConfig` from :func:`to_json_dict` output."""
    known = {f.name for f in dataclasses.fields(NetworkConfig)}
    unknown = set(data) - known
    if unknown:
        raise ConfigError(f"unknown network settings {sorted(unknown)}")
    kwargs = dict(data)
    for key in ("conv_channels", "conv_strides", "mlp"):
        if key in kwargs:
            kwargs[key] = tuple(kwargs[key])
    return NetworkConfig(**kwargs)


def train_from_json(data: dict[str, Any]) -> TrainConfig:
    """Rebuild a :class:`TrainConfig` from :func:`to_json_dict` output."""
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = set(data) - known
    if unknown:
        raise ConfigError(f"unknown training settings {sorted(unknown)}")
    return TrainConfig(**data)
