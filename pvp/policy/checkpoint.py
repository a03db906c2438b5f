"""Checkpoints without pickle: safetensors weights plus a JSON file that says what they are.

A run folder holds:

- ``policy.safetensors``: the network's weights;
- ``optimizer.safetensors``: AdamW's moments, for resuming (not needed to act);
- ``policy.json`` (format ``pvp-workbench-policy/2``): the run's settings (:class:`RunSpec`,
  the demos' digest included), the action statistics, each dataset file's path, count, digest
  and source, the scene the data was recorded in, the step, the loss history, the batch
  generator's state, package versions and the sha256 of both tensor files (a file that does
  not match is refused).

The weights file also stores the network and the action statistics it was trained with, so a
``policy.json`` edited in either (its ``image_size``, say) is refused on load. Weights that are
not finite are never written, and neither they nor non-finite optimizer moments are loaded.
A ``policy.json`` of an older format is refused in one line.

A checkpoint is written as one unit: its three files go into ``.checkpoint.tmp/`` and are
flushed to disk, that folder is renamed ``.checkpoint.new/`` (the switch: from here it is the
run's checkpoint), and its files are moved over the old ones. A reader takes each file from
``.checkpoint.new/`` while it is there, so it always reads one whole checkpoint; a crash or a
kill before the switch leaves the previous checkpoint as it was, and one after it leaves the
new one. The next run in the folder finishes or drops what was left (:func:`recover`).

While a run writes the folder it holds ``.lock`` in it (:func:`writing_run`), so a second
run of the same folder is refused.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import logging
import os
import shutil
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from pvp.errors import CheckpointError, ConfigError, DivergedError, OutputError
from pvp.locks import OutputLock
from pvp.policy.config import (
    SEGMENTS,
    NetworkConfig,
    Segment,
    TrainConfig,
    network_from_json,
    steps_for_demos,
    to_json_dict,
    train_from_json,
)
from pvp.policy.data import ActionStats
from pvp.policy.network import PolicyNetwork
from pvp.policy.sources import DataPart, PartRecord, first_difference

FORMAT = "pvp-workbench-policy/2"
_OLDER_FORMATS = ("pvp-workbench-policy/1",)
WEIGHTS_FILE = "policy.safetensors"
OPTIMIZER_FILE = "optimizer.safetensors"
META_FILE = "policy.json"
CHECKPOINT_FILES = (WEIGHTS_FILE, OPTIMIZER_FILE, META_FILE)
LOCK_FILE = ".lock"
STAGING = ".checkpoint.tmp"  # a checkpoint being written: dropped by recover()
SWITCHED = ".checkpoint.new"  # a whole checkpoint being moved into place: finished by recover()
_VERSIONED = ("torch", "numpy", "safetensors", "mujoco")

log = logging.getLogger(__name__)


def package_versions() -> dict[str, str]:
    """Versions of Python and the packages that shape a policy."""
    out = {"python": sys.version.split()[0]}
    for name in _VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


@dataclass(frozen=True)
class RunSpec:
    """Everything that decides a training run's result: one record from a study's plan to
    the worker that trains it and the checkpoint that keeps it.

    Attributes:
        data: The dataset files and the training demos taken from each.
        preset: The preset's name.
        network: The network (the preset's, with the chosen head).
        train: Training settings.
        include_unplaced: Train on unplaced demos too.
        segment: Which steps of a correction train: ``"expert"`` (the corrector's, as
            HG-DAgger) or ``"all"`` (the policy's part too); a demo without expert marks is
            the expert's throughout.
        demos_sha256: Digest of the demos the run reads (:mod:`pvp.policy.sources`); "" to
            train on what the files hold now. A checkpoint's spec always carries it.
    """

    data: tuple[DataPart, ...]
    preset: str
    network: NetworkConfig
    train: TrainConfig
    include_unplaced: bool = False
    segment: Segment = "expert"
    demos_sha256: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "data", tuple(self.data))
        if not self.data:
            raise ConfigError("give at least one --data file")
        if not all(isinstance(part, DataPart) for part in self.data):
            raise ConfigError("RunSpec.data takes DataPart(path, demos) for each file")
        if self.segment not in SEGMENTS:
            valid = ", ".join(SEGMENTS)
            raise ConfigError(f"unknown --segment {self.segment!r}: valid are {valid}")
        # The step count a preset sizes by the demos is fixed here, so every record of the
        # run (its key, policy.json, resume checks) holds the steps it actually takes.
        object.__setattr__(self, "train", steps_for_demos(self.train, self.demos))

    @property
    def demos(self) -> int:
        """Training demos over every file."""
        return sum(part.demos for part in self.data)

    def to_json(self, paths: bool = True) -> dict[str, Any]:
        """Plain JSON data; without ``paths`` the files are named by position alone (what a
        study's run key hashes: a run does not change when its folder moves)."""
        return {
            "data": [{"path": p.path if paths else "", "demos": p.demos} for p in self.data],
            "preset": self.preset,
            "network": to_json_dict(self.network),
            "train": to_json_dict(self.train),
            "include_unplaced": self.include_unplaced,
            "segment": self.segment,
            "demos_sha256": self.demos_sha256,
        }

    @staticmethod
    def from_json(data: dict[str, Any]) -> RunSpec:
        """Inverse of :meth:`to_json`."""
        return RunSpec(
            data=tuple(DataPart(str(p["path"]), int(p["demos"])) for p in data["data"]),
            preset=str(data["preset"]),
            network=network_from_json(data["network"]),
            train=train_from_json(data["train"]),
            include_unplaced=bool(data["include_unplaced"]),
            segment=str(data["segment"]),  # type: ignore[arg-type]
            demos_sha256=str(data["demos_sha256"]),
        )

    def same_run(self, other: RunSpec) -> bool:
        """Whether ``other`` trains the same policy (at a constant learning rate the step
        count may differ: a longer run continues a shorter one; a schedule's rates depend on
        the step count, so there it must match). Files are compared by their demos' digest,
        which the caller checks, not by path."""

        def comparable(spec: RunSpec) -> dict[str, Any]:
            if spec.train.schedule == "constant":
                spec = dataclasses.replace(spec, train=dataclasses.replace(spec.train, steps=1))
            return spec.to_json(paths=False) | {"demos_sha256": ""}

        return comparable(self) == comparable(other)


@dataclass(frozen=True)
class CheckpointMeta:
    """The contents of ``policy.json``.

    Attributes:
        spec: The run's settings, its ``demos_sha256`` set.
        step: Gradient steps taken.
        stats: Action normalisation (from the training demos only).
        data: Each training file: path, count, digest, source, demos chosen.
        task: The files' task.
        scene: The scene the data was recorded in, as the first file stores it (None if it
            does not say): what evaluation builds by default.
        train_loss: (step, mean training loss over the steps since the previous entry): an
            NLL, or the flow head's squared velocity error (:func:`~pvp.policy.config.loss_name`).
        val_loss: (step, validation loss); empty without validation demos.
        rng_state: The batch generator's state (numpy PCG64), to resume exactly.
        seconds: Training wall time so far.
        versions: Package versions.
        weights_sha256: sha256 of ``policy.safetensors``.
        optimizer_sha256: sha256 of ``optimizer.safetensors``.
    """

    spec: RunSpec
    step: int
    stats: ActionStats
    data: tuple[PartRecord, ...]
    task: str
    scene: dict[str, Any] | None = None
    train_loss: tuple[tuple[int, float], ...] = ()
    val_loss: tuple[tuple[int, float], ...] = ()
    rng_state: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0
    versions: dict[str, str] = field(default_factory=package_versions)
    weights_sha256: str = ""
    optimizer_sha256: str = ""

    @property
    def train_demos(self) -> int:
        """Training demos over every file."""
        return sum(len(part.selection.train) for part in self.data)

    def to_json(self) -> dict[str, Any]:
        """Plain JSON data, the format tag first."""
        return {
            "format": FORMAT,
            "spec": self.spec.to_json(),
            "step": self.step,
            "stats": self.stats.to_json(),
            "task": self.task,
            "scene": self.scene,
            "data": [part.to_json() for part in self.data],
            "train_loss": [list(p) for p in self.train_loss],
            "val_loss": [list(p) for p in self.val_loss],
            "rng_state": self.rng_state,
            "seconds": self.seconds,
            "versions": self.versions,
            "weights_sha256": self.weights_sha256,
            "optimizer_sha256": self.optimizer_sha256,
        }

    @staticmethod
    def from_json(data: dict[str, Any]) -> CheckpointMeta:
        """Inverse of :meth:`to_json`."""
        scene = data["scene"]
        return CheckpointMeta(
            spec=RunSpec.from_json(data["spec"]),
            step=int(data["step"]),
            stats=ActionStats.from_json(data["stats"]),
            data=tuple(PartRecord.from_json(p) for p in data["data"]),
            task=str(data["task"]),
            scene=dict(scene) if scene is not None else None,
            train_loss=tuple((int(s), float(v)) for s, v in data["train_loss"]),
            val_loss=tuple((int(s), float(v)) for s, v in data["val_loss"]),
            rng_state=dict(data["rng_state"]),
            seconds=float(data["seconds"]),
            versions=dict(data["versions"]),
            weights_sha256=str(data["weights_sha256"]),
            optimizer_sha256=str(data["optimizer_sha256"]),
        )


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _optimizer_tensors(optimizer: torch.optim.Optimizer) -> tuple[dict, dict[str, str]]:
    state = optimizer.state_dict()
    tensors = {}
    for index, slots in state["state"].items():
        for name, value in slots.items():
            tensors[f"state.{index}.{name}"] = torch.as_tensor(value).clone().contiguous()
    groups = [{k: v for k, v in g.items()} for g in state["param_groups"]]
    return tensors, {"param_groups": json.dumps(groups)}


_SEAL_KEY = "pvp_workbench_seal"


def _seal(meta: CheckpointMeta) -> dict[str, Any]:
    """What the weights mean, stored in the weights file itself: the network and the action
    statistics. ``policy.json`` must say the same, so an edit of either is refused on load."""
    return {"network": to_json_dict(meta.spec.network), "stats": meta.stats.to_json()}


def _seal_metadata(meta: CheckpointMeta) -> dict[str, str]:
    # One key: safetensors writes a metadata map in no fixed order, and the file is hashed.
    return {_SEAL_KEY: json.dumps(_seal(meta), sort_keys=True)}


def _non_finite_names(tensors: dict[str, torch.Tensor]) -> list[str]:
    """The tensors holding a NaN or an infinity, by name, sorted."""
    return [
        name
        for name, value in sorted(tensors.items())
        if value.is_floating_point() and not bool(torch.isfinite(value).all())
    ]


def _non_finite(tensors: dict[str, torch.Tensor]) -> str | None:
    """The first tensor holding a NaN or an infinity, by name (None if all are finite)."""
    bad = _non_finite_names(tensors)
    return bad[0] if bad else None


def save_checkpoint(
    folder: Path, net: PolicyNetwork, optimizer: torch.optim.Optimizer, meta: CheckpointMeta
) -> CheckpointMeta:
    """Write weights, optimizer state and ``policy.json`` as one unit; returns the meta as
    written.

    Raises:
        DivergedError: A weight is not finite (nothing is written; the previous checkpoint
            stays).
        OutputError: The checkpoint cannot be written (the folder keeps the previous one).
    """
    folder = Path(folder)
    staging, switched = folder / STAGING, folder / SWITCHED
    weights = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    bad = _non_finite(weights)
    if bad is not None:
        raise DivergedError(
            f"training diverged by step {meta.step}: weight {bad} is not finite; {_kept(folder)}"
        )
    tensors, extra = _optimizer_tensors(optimizer)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if switched.exists():  # a switch this process left unfinished: it goes first
            _move_into_place(folder)
        shutil.rmtree(staging, ignore_errors=True)
        staging.mkdir()
        save_file(weights, str(staging / WEIGHTS_FILE), metadata=_seal_metadata(meta))
        save_file(tensors, str(staging / OPTIMIZER_FILE), metadata=extra)
        meta = dataclasses.replace(
            meta,
            weights_sha256=_sha256(staging / WEIGHTS_FILE),
            optimizer_sha256=_sha256(staging / OPTIMIZER_FILE),
        )
        (staging / META_FILE).write_text(json.dumps(meta.to_json(), indent=1))
        for name in CHECKPOINT_FILES:
            _fsync(staging / name)
        _fsync(staging)
        os.replace(staging, switched)
        _fsync(folder)
    except (OSError, SafetensorError) as exc:
        shutil.rmtree(staging, ignore_errors=True)
        raise OutputError(f"cannot write the checkpoint in {folder}: {_why(exc)}") from None
    try:
        _move_into_place(folder)
    except OSError as exc:  # the new checkpoint is whole in SWITCHED; readers read it there
        raise OutputError(f"cannot write the checkpoint in {folder}: {_why(exc)}") from None
    return meta


def _kept(folder: Path) -> str:
    """What a run stopped by divergence keeps: the last checkpoint, if it wrote one."""
    try:
        step = read_meta(folder).step
    except CheckpointError:
        return f"no checkpoint was written in {folder}; try a lower learning rate"
    return f"the checkpoint at step {step} is kept in {folder}; try a lower learning rate"


def _why(exc: BaseException) -> str:
    text = getattr(exc, "strerror", None) or str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def _fsync(path: Path) -> None:
    """Flush a file or a folder's entries to the disk, so that a rename after it is durable."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _move_into_place(folder: Path) -> None:
    """Move the switched checkpoint's files over the folder's, then remove its folder."""
    switched = folder / SWITCHED
    for name in CHECKPOINT_FILES:
        if (switched / name).exists():  # moved already by an earlier, interrupted move
            os.replace(switched / name, folder / name)
    _fsync(folder)
    switched.rmdir()


def checkpoint_file(folder: Path, name: str) -> Path:
    """Where the folder's current checkpoint keeps ``name`` (one of ``CHECKPOINT_FILES``):
    in the switched checkpoint while it is being moved into place, else in the folder."""
    switched = Path(folder) / SWITCHED / name
    return switched if switched.exists() else Path(folder) / name


def recover(folder: Path) -> None:
    """Finish or drop what a crashed save left in ``folder`` (call it holding the lock).

    A switched checkpoint is moved into place, a staged one removed, and weights or optimizer
    files without a ``policy.json`` (a first checkpoint cut short by an earlier version) are
    removed too: none of them can be read as a checkpoint.

    Raises:
        OutputError: The folder cannot be changed.
    """
    folder = Path(folder)
    try:
        if (folder / SWITCHED).exists():
            log.warning("%s: finishing the checkpoint a crash left half moved", folder)
            _move_into_place(folder)
        if (folder / STAGING).exists():
            log.warning("%s: removing the checkpoint a crash left half written", folder)
            shutil.rmtree(folder / STAGING)
        for name in CHECKPOINT_FILES:
            (folder / f".{name}.tmp").unlink(missing_ok=True)  # an earlier version's
        lone = [n for n in (WEIGHTS_FILE, OPTIMIZER_FILE) if (folder / n).exists()]
        if lone and not (folder / META_FILE).exists():
            log.warning("%s: removing %s, left without %s", folder, ", ".join(lone), META_FILE)
            for name in lone:
                (folder / name).unlink()
    except OSError as exc:
        raise OutputError(f"cannot write --out {folder}: {_why(exc)}") from None


def run_files(folder: Path) -> list[str]:
    """The names in a run folder, less the lock of a run writing it."""
    return sorted(p.name for p in Path(folder).iterdir() if p.name != LOCK_FILE)


@contextlib.contextmanager
def writing_run(folder: Path) -> Iterator[None]:
    """Hold ``folder``'s lock while a run writes it, after finishing what a crash left.

    The folder is made if missing and removed again if the run leaves it empty.

    Raises:
        OutputError: ``folder`` is a file or cannot be made, or another run writes it.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"--out {folder} is a file; give a folder for the run")
    made = not folder.exists()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot write --out {folder}: {_why(exc)}") from None
    try:
        with OutputLock(folder / LOCK_FILE, f"--out {folder}"):
            recover(folder)
            yield
    finally:
        if made:
            with contextlib.suppress(OSError):
                folder.rmdir()  # only when empty: a run stopped before its first checkpoint


def read_meta(folder: Path) -> CheckpointMeta:
    """``policy.json`` of a run folder.

    Raises:
        CheckpointError: Missing, unreadable, or not a policy checkpoint.
    """
    path = checkpoint_file(folder, META_FILE)
    if not path.is_file():
        raise CheckpointError(f"{folder} holds no policy ({META_FILE} is missing)")
    try:
        data = json.loads(path.read_text())
        found = data.get("format")
        if found in _OLDER_FORMATS:
            raise CheckpointError(
                f"{path} is a policy of an older format ({found}; this version reads {FORMAT}); "
                "train it again"
            )
        if found != FORMAT:
            raise CheckpointError(
                f"{path} is not a pvp-workbench policy (format {found}; expected {FORMAT})"
            )
        return CheckpointMeta.from_json(data)
    except CheckpointError:
        raise
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise CheckpointError(f"{path} is damaged ({type(exc).__name__}: {exc})") from None


def _load_tensors(path: Path, what: str) -> dict[str, torch.Tensor]:
    if not path.is_file():
        raise CheckpointError(f"{path.parent}: the {what} file {path.name} is missing")
    try:
        return load_file(str(path))
    except (SafetensorError, OSError, ValueError) as exc:
        raise CheckpointError(f"{path} is damaged ({exc})") from None


def _check_finite(path: Path, tensors: dict[str, torch.Tensor]) -> None:
    """Refuse weights holding NaN or infinity: a rollout would sample from NaN (torch raises
    deep in the head), a resumed run would train on from them."""
    bad = _non_finite_names(tensors)
    if bad:
        more = f" and {len(bad) - 1} more" if len(bad) > 1 else ""
        raise CheckpointError(
            f"{path} holds weights that are not finite (NaN or infinity) in {bad[0]}{more}; "
            "train the policy again into another --out"
        )


def load_network(folder: Path, meta: CheckpointMeta | None = None) -> PolicyNetwork:
    """The trained network of a run folder, in eval mode.

    Raises:
        CheckpointError: Missing or damaged files, weights that do not match ``policy.json``
            or do not fit its network.
    """
    folder = Path(folder)
    meta = meta or read_meta(folder)
    path = checkpoint_file(folder, WEIGHTS_FILE)
    tensors = _load_tensors(path, "weights")
    if _sha256(path) != meta.weights_sha256:
        raise CheckpointError(f"{path} does not match {META_FILE} (corrupt or replaced)")
    _check_seal(path, meta)
    _check_finite(path, tensors)
    net = PolicyNetwork(meta.spec.network)
    try:
        net.load_state_dict(tensors, strict=True)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0]
        raise CheckpointError(
            f"{path} does not fit the '{meta.spec.preset}' network of {META_FILE} ({first})"
        ) from None
    return net.eval()


def _check_seal(path: Path, meta: CheckpointMeta) -> None:
    """Refuse a ``policy.json`` whose network or statistics are not the weights' own."""
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as f:
        text = (f.metadata() or {}).get(_SEAL_KEY)
    if text is None:
        raise CheckpointError(f"{path} does not say what network it holds; train it again")
    stored = json.loads(text)
    for key, wanted in json.loads(json.dumps(_seal(meta))).items():
        if stored.get(key) != wanted:
            diff = first_difference(stored.get(key), wanted) or key
            raise CheckpointError(
                f"{path} does not fit the {META_FILE} beside it: {key} {diff} (weights vs "
                f"{META_FILE}); the weights only fit the settings they were trained with"
            )


def load_optimizer_state(
    folder: Path, optimizer: torch.optim.Optimizer, meta: CheckpointMeta
) -> None:
    """Restore AdamW's moments saved by :func:`save_checkpoint`.

    Raises:
        CheckpointError: The file is missing, damaged, not the one ``policy.json`` names,
            holds non-finite moments, or is from another network.
    """
    path = checkpoint_file(folder, OPTIMIZER_FILE)
    tensors = _load_tensors(path, "optimizer")
    if _sha256(path) != meta.optimizer_sha256:
        raise CheckpointError(f"{path} does not match {META_FILE} (corrupt or replaced)")
    bad = _non_finite(tensors)
    if bad is not None:
        raise CheckpointError(f"{path}: {bad} is not finite; the run cannot resume from it")
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as f:
        groups = json.loads((f.metadata() or {}).get("param_groups", "[]"))
    state: dict[int, dict[str, torch.Tensor]] = {}
    for key, value in tensors.items():
        _, index, name = key.split(".", 2)
        state.setdefault(int(index), {})[name] = value
    try:
        optimizer.load_state_dict({"state": state, "param_groups": groups})
    except (ValueError, KeyError, RuntimeError) as exc:
        raise CheckpointError(f"{path} does not fit this network ({exc})") from None
