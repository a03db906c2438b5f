"""Behaviour cloning: maximise the likelihood of the demos' actions given their frames.

The loss is the paper's negative log-likelihood averaged over samples; AdamW with weight decay
on convolution and linear weights only. Everything random (initial weights, batches, shifts)
comes from the run's seed, and a run resumed from its last checkpoint continues exactly where
an uninterrupted run would have been (the batch generator's state is saved with the weights).
A loss that is not finite stops the run at once, keeping the last checkpoint written.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from pvp.errors import CheckpointError, ConfigError, DatasetError, DivergedError, OutputError
from pvp.policy.checkpoint import (
    META_FILE,
    CheckpointMeta,
    RunSpec,
    load_network,
    load_optimizer_state,
    read_meta,
    run_files,
    save_checkpoint,
    writing_run,
)
from pvp.policy.config import TrainConfig, learning_rate
from pvp.policy.data import ActionStats, DemoSet, build_demo_set
from pvp.policy.network import PolicyNetwork, decay_groups, frames_to_tensor
from pvp.policy.plots import write_loss_curve
from pvp.policy.sources import ReadParts, read_parts
from pvp.seeding import SeedTree

log = logging.getLogger(__name__)

LOSS_CURVE_FILE = "loss.png"
_VAL_CHUNK = 256


@dataclass(frozen=True)
class TrainProgress:
    """A progress report, sent every ``eval_every`` steps.

    Attributes:
        step: Steps done.
        steps: Steps wanted.
        loss: Mean training loss since the previous report (:func:`~pvp.policy.config.loss_name`).
        val_loss: Validation loss now (None without validation demos).
        samples_per_second: Training throughput since the previous report.
        seconds: Wall time of this process so far.
    """

    step: int
    steps: int
    loss: float
    val_loss: float | None
    samples_per_second: float
    seconds: float


@dataclass(frozen=True)
class TrainResult:
    """How a call to :func:`train_policy` ended.

    Attributes:
        folder: The run folder.
        meta: The final checkpoint's ``policy.json``.
        resumed_from: The step the run continued from (0 for a fresh run).
    """

    folder: Path
    meta: CheckpointMeta
    resumed_from: int


def _read(spec: RunSpec) -> ReadParts:
    return read_parts(spec.data, spec.train.val_demos, spec.include_unplaced, spec.segment)


def demos_digest(spec: RunSpec) -> str:
    """The ``demos_sha256`` training ``spec`` would record for the files as they are now (a
    study plans its runs with it).

    Raises:
        DatasetError: As :func:`train_policy`.
    """
    return _read(spec).demos_sha256


@dataclass
class _Data:
    train: DemoSet
    val: DemoSet | None
    read: ReadParts
    stats: ActionStats


def _load_data(spec: RunSpec) -> _Data:
    """The run's demos, checked against the digest the run was planned with (if any).

    Raises:
        DatasetError: A file cannot serve the run, or its demos are not the planned ones.
    """
    net, shift = spec.network, spec.train.shift
    read = _read(spec)
    if spec.demos_sha256 and read.demos_sha256 != spec.demos_sha256:
        files = ", ".join(part.path for part in spec.data)
        raise DatasetError(f"the demos of {files} are not the ones this run was planned on")
    size, frames, k = net.image_size, net.frames, net.chunk
    raw = (net.action_dim - 1,) if net.gripper == "binary" else ()  # a class, not a value
    train, stats = build_demo_set(
        read.train, size, frames, shift, chunk=k, segment=spec.segment, unscaled=raw
    )
    val = None
    if read.val:
        val, _ = build_demo_set(read.val, size, frames, 0, stats, k, spec.segment)
    return _Data(train, val, read, stats)


def _existing_run(folder: Path, spec: RunSpec, digest: str) -> CheckpointMeta | None:
    """The checkpoint to continue, None for a fresh run; refuses a folder of another run."""
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"--out {folder} is a file; give a folder for the run")
    if not folder.exists() or not run_files(folder):
        return None
    if not (folder / META_FILE).exists():
        raise OutputError(f"--out {folder} holds other files; choose an empty or new folder")
    meta = read_meta(folder)
    if not meta.spec.same_run(spec) or meta.spec.demos_sha256 != digest:
        raise CheckpointError(
            f"--out {folder} holds another run (different settings or data); choose another "
            "--out, or repeat that run's command to resume it"
        )
    if meta.step > spec.train.steps:
        raise CheckpointError(
            f"--out {folder} already holds {meta.step} steps, more than --steps {spec.train.steps}"
        )
    return meta


_pinned_threads: list[int] = []  # the thread counts pinned now, outermost first


@contextlib.contextmanager
def pinned_torch(threads: int) -> Iterator[None]:
    """Fixed thread count and deterministic kernels, restored afterwards, so a result does
    not depend on the machine's cores. Inside a pin of the same count it changes nothing: a
    study pins once for training and evaluation together.

    Raises:
        ConfigError: Inside a pin of another thread count.
    """
    if _pinned_threads:
        if _pinned_threads[-1] != threads:
            raise ConfigError(
                f"torch is pinned to {_pinned_threads[-1]} threads; a run of {threads} cannot "
                "share it"
            )
        yield
        return
    old_threads = torch.get_num_threads()
    old_det = torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)
    _pinned_threads.append(threads)
    try:
        yield
    finally:
        _pinned_threads.pop()
        torch.set_num_threads(old_threads)
        torch.use_deterministic_algorithms(old_det)


def _build(spec: RunSpec, device: torch.device) -> tuple[PolicyNetwork, torch.optim.AdamW]:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(SeedTree(spec.train.seed).policy_weights_seed())
        net = PolicyNetwork(spec.network)
    net.to(device)
    groups = decay_groups(net, spec.train.weight_decay)
    return net, torch.optim.AdamW(groups, lr=spec.train.lr)


def _tensors(batch: tuple, device: torch.device) -> tuple[torch.Tensor, ...]:
    frames, actions, mask = batch
    x = frames_to_tensor(frames).to(device)
    return x, torch.from_numpy(actions).to(device), torch.from_numpy(mask).to(device)


def validation_loss(net: PolicyNetwork, data: DemoSet, device: torch.device) -> float:
    """Mean loss over every sample of ``data`` (centre crop, no augmentation): the NLL of a
    mixture head, the flow-matching error of a flow head (on noise drawn from a fixed seed,
    so every validation of a run sees the same draws)."""
    net.eval()
    total = 0.0
    noise = np.random.default_rng(0)
    with torch.no_grad():
        for start in range(0, len(data.rows), _VAL_CHUNK):
            rows = data.rows[start : start + _VAL_CHUNK]
            x, y, mask = _tensors(data.batch(rows, None), device)
            total += float(net.loss(x, y, mask, noise).sum())
    net.train()
    return total / len(data.rows)


def _step(net, optimizer, data: DemoSet, rng, cfg: TrainConfig, step: int, device) -> float:
    rows = data.rows[rng.integers(0, len(data.rows), size=cfg.batch_size)]
    x, y, mask = _tensors(data.batch(rows, rng), device)
    for group in optimizer.param_groups:
        group["lr"] = learning_rate(cfg, step)
    low = cfg.precision == "bfloat16"
    with torch.autocast(device.type, dtype=torch.bfloat16, enabled=low):
        loss = net.loss(x, y, mask, rng).mean()
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
    return float(loss.detach())


def _start(spec: RunSpec, folder: Path, data: _Data, device) -> tuple:
    """Network, optimizer, batch generator and meta: fresh, or from the last checkpoint."""
    read = data.read
    existing = _existing_run(folder, spec, read.demos_sha256)
    net, optimizer = _build(spec, device)
    rng = SeedTree(spec.train.seed).policy_batches()
    spec = dataclasses.replace(spec, demos_sha256=read.demos_sha256)
    if existing is None:
        meta = CheckpointMeta(spec, 0, data.stats, read.records, read.task, read.scene)
        return net, optimizer, rng, meta
    net.load_state_dict(load_network(folder, existing).state_dict())
    load_optimizer_state(folder, optimizer, existing)
    rng.bit_generator.state = existing.rng_state
    meta = dataclasses.replace(existing, spec=spec, data=read.records)
    log.info("resuming %s at step %d", folder, existing.step)
    return net, optimizer, rng, meta


def train_policy(
    spec: RunSpec,
    folder: str | Path,
    *,
    on_progress: Callable[[TrainProgress], None] | None = None,
    device: str | None = None,
) -> TrainResult:
    """Train (or continue training) the policy ``spec`` describes into ``folder``.

    Uses a GPU when one is present unless ``device`` says otherwise. A KeyboardInterrupt
    keeps the last checkpoint written (every ``checkpoint_every`` steps) and propagates.

    Raises:
        DatasetError: A file is not a dataset or holds too few demos, the files are of
            different worlds, or their demos are not the ones ``spec.demos_sha256`` names.
        DivergedError: A loss or weight stopped being finite (the last checkpoint stays).
        CheckpointError / OutputError: ``folder`` holds another run, cannot be written, or
            another run is writing it.
    """
    folder = Path(folder)
    dev = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
    with writing_run(folder):  # first: a second run of the folder is refused before any work
        data = _load_data(spec)
        with pinned_torch(spec.train.threads):
            net, optimizer, rng, meta = _start(spec, folder, data, dev)
            resumed_from = meta.step
            meta = _loop(spec, folder, data, net, optimizer, rng, meta, dev, on_progress)
    return TrainResult(folder, meta, resumed_from)


def _last_checkpoint(folder: Path, meta: CheckpointMeta) -> str:
    if meta.weights_sha256:  # set by the save that wrote it, or by the run resumed
        return f"the checkpoint at step {meta.step} is kept in {folder}; try a lower learning rate"
    return f"no checkpoint was written in {folder}; try a lower learning rate"


def _loop(spec, folder, data: _Data, net, optimizer, rng, meta, dev, on_progress):
    cfg = spec.train
    t0, seconds0 = time.perf_counter(), meta.seconds
    train_loss, val_loss = list(meta.train_loss), list(meta.val_loss)
    running, since, tick = 0.0, 0, time.perf_counter()
    net.train()
    for step in range(meta.step, cfg.steps):
        loss = _step(net, optimizer, data.train, rng, cfg, step, dev)
        if not math.isfinite(loss):
            raise DivergedError(
                f"training diverged: the loss at step {step + 1} is {loss}; "
                f"{_last_checkpoint(folder, meta)}"
            )
        running += loss
        since += 1
        done = step + 1
        if done % cfg.eval_every == 0 or done == cfg.steps:
            train_loss.append((done, running / since))
            val = validation_loss(net, data.val, dev) if data.val is not None else None
            if val is not None:
                val_loss.append((done, val))
            now = time.perf_counter()
            if on_progress is not None:
                rate = since * cfg.batch_size / max(now - tick, 1e-9)
                on_progress(TrainProgress(done, cfg.steps, running / since, val, rate, now - t0))
            running, since, tick = 0.0, 0, now
        if done % cfg.checkpoint_every == 0 or done == cfg.steps:
            meta = dataclasses.replace(
                meta,
                step=done,
                train_loss=tuple(train_loss),
                val_loss=tuple(val_loss),
                rng_state=rng.bit_generator.state,
                seconds=seconds0 + time.perf_counter() - t0,
            )
            meta = save_checkpoint(folder, net, optimizer, meta)
            write_loss_curve(meta, folder / LOSS_CURVE_FILE)
    return meta
