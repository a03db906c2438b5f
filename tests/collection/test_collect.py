"""Collection-level checks: replay, crash safety with --resume, bad input, the pose log."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import mujoco
import numpy as np
import pytest

from pvp.collection import cycle
from pvp.collection.bundle import SimBundle
from pvp.collection.config import CollectionConfig
from pvp.collection.cycle import PvPCycle
from pvp.collection.place import PLACE_STIFFNESS, execute_actions
from pvp.collection.run import collect
from pvp.dataset import open_dataset
from pvp.sim.panda import FINGER_CLOSED_TARGET
from pvp.sim.placement import check_placement
from pvp.sim.robot import SimRobot
from pvp.sim.scene import build_scene
from pvp.sim.world import SimWorld
from tests.processes import spawn
from workbench.cli import main

ROOT = Path(__file__).resolve().parents[2]
REPLAY_TOLERANCE = 0.002  # m: replaying the stored actions puts the object back this close


@pytest.fixture(scope="module")
def one_episode(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("collect") / "pvp.hdf5"
    collect(CollectionConfig(seed=0), 1, out)
    return out


def _content(path: Path) -> dict[str, object]:
    """Every array and attribute of a dataset file, but the package versions it records."""
    out: dict[str, object] = {}

    def visit(name: str, item) -> None:
        for key, value in item.attrs.items():
            if key != "versions_json":
                out[f"{name}@{key}"] = value.item() if isinstance(value, np.generic) else value
        if isinstance(item, h5py.Dataset):
            out[name] = (item.dtype.str, item.shape, item[()].tobytes())

    with h5py.File(path, "r") as f:
        f.visititems(visit)
    return out


def test_the_same_command_and_seed_write_the_same_content(one_episode: Path, tmp_path) -> None:
    again = tmp_path / "again.hdf5"
    collect(CollectionConfig(seed=0), 1, again)
    assert _content(again) == _content(one_episode)


def test_episode_layout(one_episode: Path) -> None:
    r = open_dataset(one_episode)
    assert r.num_episodes == 1 and r.meta.source == "pvp"
    ep = r.episode(0)
    t = ep.num_samples
    assert ep.obs["wrist_rgb"].shape == (t, 128, 128, 3)
    assert ep.states.shape[0] == t
    # N = 5 release steps: identity pose, gripper open; before them the gripper is closed.
    np.testing.assert_array_equal(ep.actions[-5:], np.zeros((5, 7)))
    assert np.all(ep.actions[:-5, 6] == 1.0)
    # L and K are recorded: the query "plates" keeps the plates' candidates (K >= 1) and
    # prunes those sampled on the rack and the table (K < L).
    assert 1 <= ep.attrs["num_pruned"] < ep.attrs["num_candidates"]
    assert ep.attrs["placed"] is True and r.placed_indices() == (0,)  # only placed ones kept
    # The demo length follows from the retrieval: M_bar = ceil(duration / 0.2) steps + N.
    m_bar = int(np.ceil(ep.attrs["retrieval_seconds"] / 0.2 - 1e-9))
    assert t == m_bar + 5
    # 120 Hz log: samples = duration * 120 + 1 (to one sample).
    assert abs(ep.attrs["retrieval_samples"] - (ep.attrs["retrieval_seconds"] * 120 + 1)) <= 1.5


def test_replay_from_stored_start_state_reproduces_the_placement(one_episode: Path) -> None:
    ep = open_dataset(one_episode).episode(0)
    scene = build_scene(CollectionConfig().scene)
    robot = SimRobot(scene)
    robot.reset(np.array(ep.states[0]))
    robot.set_stiffness(PLACE_STIFFNESS)
    start = np.eye(4)
    q = ep.obs["target_pose"][0]
    from pvp.se3 import quat_to_matrix

    start[:3, :3] = quat_to_matrix(q[3:])
    start[:3, 3] = q[:3]
    robot.set_target(start)
    robot.gripper_target = FINGER_CLOSED_TARGET
    execute_actions(SimWorld(robot), np.array(ep.actions), 0.2)
    name = ep.attrs["object"]
    result = check_placement(robot, name)
    assert result.success, result.reason
    assert result.target == ep.attrs["placed_target"]
    final = scene.object_pose(name)[:3, 3]
    recorded = np.array([ep.attrs["placed_x"], ep.attrs["placed_y"], ep.attrs["placed_z"]])
    assert np.linalg.norm(final - recorded) < REPLAY_TOLERANCE


def _cli(*args: str) -> subprocess.Popen:
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONPATH=str(ROOT))
    return spawn(
        [sys.executable, "-m", "workbench.cli", *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def _episodes(path: Path) -> int:
    try:
        return open_dataset(path).num_episodes
    except Exception:  # the file may not exist yet, or be mid-write
        return 0


def test_sigkill_leaves_complete_episodes_and_resume_finishes(tmp_path: Path) -> None:
    out = tmp_path / "killed.hdf5"
    proc = _cli("collect", "--episodes", "4", "--out", str(out))
    deadline = time.time() + 240
    while _episodes(out) < 1 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert proc.poll() is None, "collect ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    r = open_dataset(out)
    assert 1 <= r.num_episodes < 4
    for i in range(r.num_episodes):
        assert r.episode(i).num_samples > 5
    proc = _cli("collect", "--episodes", "2", "--out", str(out), "--resume")
    _, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err.decode()
    assert open_dataset(out).num_episodes >= 2


@pytest.mark.parametrize(
    "args, message",
    [
        (["--query", "purple teapot"], "no object matches"),
        (["--episodes", "0"], "--episodes must be a positive integer"),
    ],
)
def test_bad_collect_input_is_one_line_exit_2(tmp_path, capsys, args, message) -> None:
    out = tmp_path / "x.hdf5"
    assert main(["collect", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_resume_of_a_non_dataset_or_other_settings_is_refused(
    tmp_path, capsys, one_episode
) -> None:
    junk = tmp_path / "junk.hdf5"
    junk.write_bytes(b"not a dataset")
    assert main(["collect", "--out", str(junk), "--resume", "--episodes", "2"]) == 2
    assert "not a pvp-workbench dataset" in capsys.readouterr().err
    assert junk.read_bytes() == b"not a dataset"
    before = one_episode.read_bytes()
    assert main(["collect", "--out", str(one_episode), "--resume", "--seed", "7"]) == 2
    assert "cannot resume" in capsys.readouterr().err
    assert one_episode.read_bytes() == before
    assert main(["info", str(junk)]) == 2


def test_info_summarises(one_episode, capsys) -> None:
    assert main(["info", str(one_episode)]) == 0
    out = capsys.readouterr().out
    assert "source pvp" in out and "episodes 1" in out


def test_intervention_resets_the_scene() -> None:
    with SimBundle(CollectionConfig(seed=0)) as c:
        c.robot.step(10)
        c.scene.data.qpos[c.scene.finger_qpos_adr] = 0.0
        c.reset_scene()
        np.testing.assert_allclose(c.scene.get_state(), c.scene.initial_state)


def test_a_cycle_the_physics_cannot_step_is_an_intervention_and_the_run_goes_on(
    monkeypatch,
) -> None:
    calls = []

    def overflows_once(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise mujoco.FatalError("mj_stackAlloc: out of memory, stack overflow\n ncon = 443")
        return real(*args, **kwargs)

    real = cycle.execute_actions
    monkeypatch.setattr(cycle, "execute_actions", overflows_once)
    with SimBundle(CollectionConfig(seed=0)) as bundle:
        c = PvPCycle(bundle)
        failed = c.run_cycle()
        assert failed.outcome == "intervention" and c.episodes == 0
        assert failed.reason == "physics failure: mj_stackAlloc: out of memory, stack overflow"
        np.testing.assert_array_equal(bundle.scene.get_state(), bundle.start_state)  # re-stood
        assert c.run_cycle().outcome == "success" and c.episodes == 1
