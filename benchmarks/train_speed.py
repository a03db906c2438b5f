"""Training and evaluation speed: one run against the baseline recipe, the data pipeline's
share, the heads' cost per rollout step, and rollouts per minute.

A run: the cpu preset's training against the baseline recipe (float32, a constant learning
rate of 1e-3, 3000 steps of batch 64), on the same demos and seed, in turn in this process:
the baseline recipe on the former cpu network (single actions, plain keypoints) and on the
preset's network, then the preset itself. Wall time, samples a second, and the validation
loss each ends at (target: the preset at least 3 times faster than the baseline, to a
validation loss no worse than the baseline recipe's on the same network).

Training throughput: for each preset, gradient steps fed by the real loader (uint8 frames in
memory, stacking, random shift, conversion to tensors) against the same network fed
synthetic tensors already in memory; the printed ratio is loader samples/s over synthetic
samples/s (target >= 0.9: the data pipeline costs at most a tenth of a step).

Heads: milliseconds per rollout step (frame stack, forward, chunk handling) of the cpu
network with each head and chunk length, untrained (the cost does not depend on the weights).

torch.compile (``--compile``): the cpu preset's training step with the encoder and MLP
compiled by TorchInductor against the same step in eager mode, from the same weights on the
same loader batches, in turn in this process: samples a second after warm-up, the time the
compilation took, and whether the two end at bit-identical weights (and losses).

Evaluation: rollouts per minute of a policy from held-out starts, split into physics
(``mj_step``), rendering (wrist frames), the network, and the rest; drawing the starts is
timed apart (a comparison draws them once for every policy).

    python benchmarks/train_speed.py --data data/pvp.hdf5 --ckpt runs/pvp32 [--demos 32]

Without ``--data`` it collects 8 PvP demos into a temporary file first; without ``--ckpt`` the
evaluation uses a freshly initialised CPU-preset policy (rollouts then run to the horizon or
until the plate drops, so their length differs from a trained policy's).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from timing import Timer  # noqa: E402  (benchmarks/ is the script folder)

from pvp.collection.config import CollectionConfig  # noqa: E402
from pvp.collection.run import collect  # noqa: E402
from pvp.dataset import open_dataset  # noqa: E402
from pvp.evaluation.evaluate import evaluate  # noqa: E402
from pvp.evaluation.starts import make_starts  # noqa: E402
from pvp.policy.checkpoint import RunSpec  # noqa: E402
from pvp.policy.config import NetworkConfig, TrainConfig, preset  # noqa: E402
from pvp.policy.data import ActionStats, load_demo_set, select_demos  # noqa: E402
from pvp.policy.network import PolicyNetwork, decay_groups, frames_to_tensor  # noqa: E402
from pvp.policy.runner import LearnedPolicy  # noqa: E402
from pvp.policy.sources import DataPart  # noqa: E402
from pvp.policy.train import train_policy  # noqa: E402
from pvp.sim import sensors  # noqa: E402
from pvp.words import counted  # noqa: E402

TARGET_RATIO = 0.9


BASELINE = TrainConfig(steps=3000, batch_size=64, lr=1e-3)  # the former cpu recipe
FORMER_NETWORK = NetworkConfig()  # the former cpu network: single actions, plain keypoints
TARGET_SPEEDUP = 3.0


def _timed_run(data: Path, demos: int, network, train, folder: Path) -> tuple[float, float]:
    """Wall time and final validation loss of one training run."""
    spec = RunSpec((DataPart(str(data), demos),), "cpu", network, train)
    t0 = time.perf_counter()
    result = train_policy(spec, folder, device="cpu")
    return time.perf_counter() - t0, result.meta.val_loss[-1][1]


def bench_run(data: Path, demos: int) -> None:
    """The cpu preset's run against the baseline recipe, on the preset's network and on the
    former one: wall time, samples a second and the validation loss each ends at. Losses
    compare on one network only (a chunk's loss sums over its K actions)."""
    p = preset("cpu", "gmm")
    runs = (
        ("former network, baseline recipe", FORMER_NETWORK, BASELINE),
        ("cpu network, baseline recipe", p.network, BASELINE),
        ("cpu preset", p.network, p.train),
    )
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for i, (label, network, train) in enumerate(runs):
            rows[label] = _timed_run(data, demos, network, train, Path(tmp) / str(i))
            seconds, val = rows[label]
            print(
                f"  {label:32s}: {train.steps} steps of {train.batch_size}, {train.precision}, "
                f"{train.schedule} lr {train.lr:g}: {seconds:.0f} s, "
                f"{train.steps * train.batch_size / seconds:.0f} samples/s, "
                f"validation loss {val:.3f}",
                flush=True,
            )
    former, same_net, new = (rows[label] for label, _, _ in runs)
    print(
        f"speed-up of a run over the former one {former[0] / new[0]:.2f}, over the baseline "
        f"recipe on the same network {same_net[0] / new[0]:.2f} (target >= {TARGET_SPEEDUP}); "
        f"validation loss {new[1]:.3f} against {same_net[1]:.3f} "
        f"({'no worse' if new[1] <= same_net[1] else 'worse'})"
    )


def bench_heads(calls: int) -> None:
    """Milliseconds per rollout step of each head and chunk length."""
    torch.set_num_threads(1)
    frames = np.random.default_rng(0).integers(0, 255, (calls, 128, 128, 3), dtype=np.uint8)
    stats = ActionStats(np.zeros(7), np.ones(7))
    for head, chunk in (("gmm", 1), ("gmm", 8), ("flow", 8)):
        cfg = dataclasses.replace(preset("cpu", head).network, chunk=chunk)
        policy = LearnedPolicy(PolicyNetwork(cfg), stats)
        policy.reset(0)
        for f in frames[:5]:
            policy.act(f)
        t0 = time.perf_counter()
        for f in frames:
            policy.act(f)
        ms = 1000 * (time.perf_counter() - t0) / calls
        print(f"  {head} head, chunk {chunk}: {ms:.2f} ms per rollout step")


def _steps_per_second(net, opt, batches, steps: int, precision: str) -> float:
    """Samples per second over ``steps`` optimiser steps drawn from ``batches()``, the
    forward pass in the preset's precision."""
    rng = np.random.default_rng(0)

    def step() -> int:
        x, y, m = batches()
        opt.zero_grad()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bfloat16"):
            loss = net.loss(x, y, m, rng).mean()
        loss.backward()
        opt.step()
        return x.shape[0]

    for _ in range(2):  # warm-up: allocator and kernel choice
        step()
    t0 = time.perf_counter()
    n = sum(step() for _ in range(steps))
    return n / (time.perf_counter() - t0)


def bench_training(data: Path, name: str, steps: int) -> None:
    """Loader-fed against tensor-fed training of one preset."""
    p = preset(name, "gmm")
    cfg, tc = p.network, p.train
    torch.set_num_threads(tc.threads)
    reader = open_dataset(data)
    sel = select_demos(reader, min(8, len(reader.placed_indices())), 0)
    demos, _ = load_demo_set(
        reader, sel.train, cfg.image_size, cfg.frames, tc.shift, chunk=cfg.chunk
    )
    rng = np.random.default_rng(0)

    def real():
        frames, actions, mask = demos.batch(rng.integers(0, len(demos), tc.batch_size), rng)
        return frames_to_tensor(frames), torch.from_numpy(actions), torch.from_numpy(mask)

    channels = 3 * cfg.frames
    x = torch.rand(tc.batch_size, channels, cfg.image_size, cfg.image_size) * 2 - 1
    y = torch.randn(tc.batch_size, cfg.chunk, cfg.action_dim)
    m = torch.ones(tc.batch_size, cfg.chunk)
    rates = {}
    for label, batches in (("synthetic tensors", lambda: (x, y, m)), ("real loader", real)):
        torch.manual_seed(0)
        net = PolicyNetwork(cfg)
        opt = torch.optim.AdamW(decay_groups(net, tc.weight_decay), lr=tc.lr)
        rates[label] = _steps_per_second(net, opt, batches, steps, tc.precision)
    ratio = rates["real loader"] / rates["synthetic tensors"]
    print(
        f"{name} preset ({cfg.encoder}, {cfg.image_size}px, batch {tc.batch_size}, "
        f"{tc.precision}, {counted(tc.threads, 'thread')}): "
        f"synthetic {rates['synthetic tensors']:.0f} samples/s, "
        f"loader {rates['real loader']:.0f} samples/s, ratio {ratio:.2f} "
        f"(target >= {TARGET_RATIO}); a {tc.steps}-step run: "
        f"{tc.steps * tc.batch_size / rates['real loader'] / 60:.1f} min"
    )


def _compile_run(net, opt, batches, steps: int) -> tuple[list[float], float]:
    """Losses of ``steps`` bfloat16 training steps on ``batches`` and their samples/s."""
    losses, t0, n = [], time.perf_counter(), 0
    for x, y, m in batches[:steps]:
        opt.zero_grad(set_to_none=True)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            loss = net.loss(x, y, m, np.random.default_rng(0)).mean()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
        n += x.shape[0]
    return losses, n / (time.perf_counter() - t0)


def _fixed_batches(data: Path, cfg, tc, count: int) -> list[tuple[torch.Tensor, ...]]:
    """``count`` training batches from the loader (8 demos of ``data``), drawn up front."""
    reader = open_dataset(data)
    sel = select_demos(reader, min(8, len(reader.placed_indices())), 0)
    demos, _ = load_demo_set(
        reader, sel.train, cfg.image_size, cfg.frames, tc.shift, chunk=cfg.chunk
    )
    rng = np.random.default_rng(0)
    out = []
    for _ in range(count):
        frames, actions, mask = demos.batch(rng.integers(0, len(demos), tc.batch_size), rng)
        out.append((frames_to_tensor(frames), torch.from_numpy(actions), torch.from_numpy(mask)))
    return out


def bench_compile(data: Path, steps: int) -> None:
    """The cpu preset's training step compiled by torch.compile against eager mode."""
    p = preset("cpu", "gmm")
    cfg, tc = p.network, p.train
    torch.set_num_threads(tc.threads)
    torch.use_deterministic_algorithms(True)
    warm = 3
    batches = _fixed_batches(data, cfg, tc, warm + steps)  # the same batches for both
    results = {}
    for label in ("eager", "compiled"):
        torch.manual_seed(0)
        net = PolicyNetwork(cfg)
        opt = torch.optim.AdamW(decay_groups(net, tc.weight_decay), lr=tc.lr)
        if label == "compiled":
            net.features = torch.compile(net.features)  # encoder + MLP: nearly all the work
        t0 = time.perf_counter()
        first, _ = _compile_run(net, opt, batches, warm)  # compiles (forward and backward)
        warm_s = time.perf_counter() - t0
        losses, rate = _compile_run(net, opt, batches[warm:], steps)
        weights = torch.cat([q.detach().flatten() for q in net.parameters()])
        results[label] = (first + losses, rate, warm_s, weights)
    (el, er, ew, eweights), (cl, cr, cw, cweights) = results["eager"], results["compiled"]
    same = el == cl and torch.equal(eweights, cweights)
    gap = float((eweights - cweights).abs().max())
    print(
        f"torch.compile, cpu preset ({tc.precision}, batch {tc.batch_size}, "
        f"{counted(tc.threads, 'thread')}, {steps} timed steps): eager {er:.0f} samples/s, "
        f"compiled {cr:.0f} samples/s, ratio {cr / er:.2f}; the first {warm} steps took "
        f"{ew:.1f} s eager and {cw:.1f} s compiled (compilation); weights after "
        f"{warm + steps} steps {'bit-identical' if same else f'differ (largest {gap:.2e})'}"
    )


def _policy(ckpt: Path | None):
    if ckpt is not None:
        return LearnedPolicy.load(ckpt, "sample")[0], str(ckpt)
    net = PolicyNetwork(preset("cpu", "gmm").network)
    stats = ActionStats(np.zeros(7), np.full(7, 0.01))
    return LearnedPolicy(net, stats), "an untrained cpu-preset policy"


def bench_evaluation(ckpt: Path | None, rollouts: int) -> None:
    """Rollouts per minute, and where their time goes."""
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    starts = make_starts("dishrack", rollouts, seed=0)
    start_seconds = time.perf_counter() - t0
    policy, what = _policy(ckpt)
    step = Timer(mujoco.mj_step)
    mujoco.mj_step = step  # robot.py looks it up on the module at call time
    render = Timer(sensors._Camera.rgb)
    sensors._Camera.rgb = lambda self: render(self)
    network = Timer(policy.act)
    policy.act = network
    t0 = time.perf_counter()
    records = evaluate(policy, "dishrack", starts)
    wall = time.perf_counter() - t0
    steps = sum(r.steps for r in records)
    print(
        f"evaluation of {what}: {rollouts} rollouts ({steps} policy steps) in {wall:.1f} s: "
        f"{60 * rollouts / wall:.1f} rollouts/min; drawing the starts took {start_seconds:.1f} s "
        f"({start_seconds / rollouts:.2f} s each)"
    )
    rest = wall - step.seconds - render.seconds - network.seconds
    for label, sec in (
        ("physics (mj_step, the controller inside)", step.seconds),
        ("rendering (wrist frames)", render.seconds),
        ("network (resize, frame stack, forward)", network.seconds),
        ("the rest (placement test, loop)", rest),
    ):
        print(f"  {label:40s} {sec:7.1f} s  {100 * sec / wall:5.1f} %")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=None, help="a PvP dataset (default: collect 8)")
    p.add_argument("--ckpt", type=Path, default=None, help="a trained run folder")
    p.add_argument("--steps", type=int, default=30, help="timed steps per preset (cpu)")
    p.add_argument("--rollouts", type=int, default=8)
    p.add_argument("--demos", type=int, default=32, help="training demos of the timed runs")
    p.add_argument("--no-run", action="store_true", help="skip the two timed training runs")
    p.add_argument(
        "--compile",
        type=int,
        default=0,
        metavar="STEPS",
        help="only time torch.compile's training step against eager mode over STEPS steps",
    )
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data = args.data
        if data is None:
            data = Path(tmp) / "pvp.hdf5"
            collect(CollectionConfig(noise=True), args.demos + 4, data)
        if args.compile:
            bench_compile(data, args.compile)
            return
        if not args.no_run:
            bench_run(data, args.demos)
        bench_training(data, "cpu", args.steps)
        bench_training(data, "paper", max(3, args.steps // 10))
    print("heads:")
    bench_heads(100)
    bench_evaluation(args.ckpt, args.rollouts)


if __name__ == "__main__":
    main()
