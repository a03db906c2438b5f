"""Dataset format: round trips, resume, masks, bad files, crash safety."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import numpy as np
import pytest

from pvp.dataset import (
    FORMAT,
    DatasetMeta,
    DatasetWriter,
    EpisodeData,
    format_summary,
    open_dataset,
    stack_frames,
    summarize,
)
from pvp.errors import DatasetError, OutputError
from tests.processes import spawn

REPO = Path(__file__).resolve().parents[1]
STATE_DIM = 9


def make_meta(**changes) -> DatasetMeta:
    kwargs = {
        "source": "pvp",
        "teacher": "none",
        "task": "plate_rack",
        "noise_augmented": True,
        "seed": 7,
        "config": {"reversal": {"dt": 0.2, "release_steps": 5}, "noise": [0.005, 0.5]},
    }
    kwargs.update(changes)
    return DatasetMeta(**kwargs)


def episode_arrays(i: int, extra: bool = False) -> tuple[np.ndarray, np.ndarray, dict]:
    """Deterministic content for episode i, so a reader can check it is intact."""
    t = 3 + i % 4
    actions = np.full((t, 7), float(i)) + np.arange(t)[:, None] * 0.01
    states = np.arange(t * STATE_DIM, dtype=float).reshape(t, STATE_DIM) + 100 * i
    obs = {
        "wrist_rgb": np.full((t, 128, 128, 3), i % 256, dtype=np.uint8),
        "ee_pose": np.tile([0.1 * i, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0], (t, 1)),
        "gripper": np.ones((t, 1)),
    }
    if extra:
        obs["object_pos"] = np.full((t, 3), -float(i), dtype=np.float32)
    return actions, states, obs


def episode(i: int, extra: bool = False, attrs: dict | None = None) -> EpisodeData:
    """Episode i of :func:`episode_arrays`, ready to write."""
    return EpisodeData(*episode_arrays(i, extra), attrs or {})


def check_episode(reader, i: int, extra: bool = False) -> None:
    actions, states, obs = episode_arrays(i, extra)
    ep = reader.episode(i)
    np.testing.assert_array_equal(ep.actions, actions)
    np.testing.assert_array_equal(ep.states, states)
    assert set(ep.obs) == set(obs)
    for key, arr in obs.items():
        np.testing.assert_array_equal(ep.obs[key], arr)
        assert ep.obs[key].dtype == arr.dtype or key in ("ee_pose", "gripper")


def write(path: Path, n: int, meta: DatasetMeta | None = None, extra: bool = False):
    w = DatasetWriter(path, meta or make_meta())
    for i in range(n):
        assert w.add_episode(episode(i, extra, {"success": True, "attempt": i})) == i
    return w


def test_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    w = write(path, 3, extra=True)
    assert w.episodes == 3
    r = open_dataset(path)
    assert r.meta == make_meta()
    assert r.num_episodes == 3
    assert r.lengths == (3, 4, 5)
    for i in range(3):
        check_episode(r, i, extra=True)
    ep = r.episode(1)
    assert ep.attrs == {"success": True, "attempt": 1}
    assert ep.num_samples == 4
    assert ep.actions.dtype == np.float64 and ep.obs["wrist_rgb"].dtype == np.uint8
    with pytest.raises(ValueError):
        ep.actions[0, 0] = 1.0  # read-only
    assert {"numpy", "h5py", "python"} <= set(r.versions)
    assert r.env_args["env_name"] == "plate_rack"
    with h5py.File(path, "r") as f:
        a = f["data"].attrs
        assert a["format"] == FORMAT
        assert a["total"] == 12
        assert a["interventions"] == 0
        assert sorted(f["data"]) == ["demo_0", "demo_1", "demo_2"]
        assert f["data/demo_2"].attrs["num_samples"] == 5
        assert f["data/demo_2/obs/wrist_rgb"].shape == (5, 128, 128, 3)
        assert f["data/demo_0/obs/ee_pose"].shape == (3, 7)
        assert f["data/demo_0/obs/gripper"].shape == (3, 1)
    with pytest.raises(IndexError):
        r.episode(3)


def test_images_are_stored_as_hdf5s_own_gzip_filter_stores_them(tmp_path: Path) -> None:
    # The writer deflates each frame once, to size the write and to write its chunk.
    actions, states, obs = episode_arrays(0)
    rng = np.random.default_rng(4)
    obs["wrist_rgb"] = (rng.random(obs["wrist_rgb"].shape) * 60).astype(np.uint8)
    path = tmp_path / "d.hdf5"
    DatasetWriter(path, make_meta()).add_episode(EpisodeData(actions, states, obs, {}))
    reference = tmp_path / "filter.hdf5"
    with h5py.File(reference, "w") as f:
        f.create_dataset(
            "x",
            data=obs["wrist_rgb"],
            chunks=(1, 128, 128, 3),
            compression="gzip",
            compression_opts=4,
        )
    with h5py.File(path, "r") as f, h5py.File(reference, "r") as ref:
        images = f["data/demo_0/obs/wrist_rgb"]
        assert images.compression == "gzip" and images.chunks == (1, 128, 128, 3)
        np.testing.assert_array_equal(images[()], obs["wrist_rgb"])
        for i in range(len(obs["wrist_rgb"])):
            ours = images.id.read_direct_chunk((i, 0, 0, 0))
            theirs = ref["x"].id.read_direct_chunk((i, 0, 0, 0))
            assert ours == theirs
    np.testing.assert_array_equal(open_dataset(path).episode(0).obs["wrist_rgb"], obs["wrist_rgb"])


def test_extra_attributes_join_the_episode_own(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    w = DatasetWriter(path, make_meta())
    w.add_episode(episode(0, attrs={"object": "red_plate", "checked": False}), {"checked": True})
    w.add_episode(episode(1), {"seed": 7})
    r = open_dataset(path)
    assert r.episode(0).attrs == {"object": "red_plate", "checked": True}
    assert r.episode(1).attrs == {"seed": 7}


def test_an_append_waits_for_a_reader_that_holds_the_file(tmp_path: Path) -> None:
    # `pvp-workbench info` on a file a collection is writing holds HDF5's lock for a moment;
    # the collection must wait for it, not fail.
    path = tmp_path / "d.hdf5"
    w = write(path, 1)
    reader = spawn(
        [
            sys.executable,
            "-c",
            f"import h5py, time; f = h5py.File({str(path)!r}, 'r'); "
            "print('open', flush=True); time.sleep(1.0)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert reader.stdout.readline().strip() == "open"
    with pytest.raises(OSError, match="unable to lock file"):
        h5py.File(path, "a")  # the lock is real
    w.add_episode(episode(1))
    reader.wait()
    assert open_dataset(path).num_episodes == 2


def test_existing_file_is_refused_without_resume(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    write(path, 1)
    with pytest.raises(DatasetError, match="--resume.*--out"):
        DatasetWriter(path, make_meta())
    assert open_dataset(path).num_episodes == 1


def test_resume_appends_and_keeps_counters(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    w = write(path, 2)
    assert w.add_intervention() == 1
    w.close()
    w2 = DatasetWriter(path, make_meta(), resume=True)
    assert w2.episodes == 2
    assert w2.interventions == 1
    assert w2.add_episode(episode(2)) == 2
    assert w2.add_intervention() == 2
    r = open_dataset(path)
    assert r.num_episodes == 3
    assert r.interventions == 2
    for i in range(3):
        check_episode(r, i)
    with h5py.File(path, "r") as f:
        assert f["data"].attrs["total"] == sum(r.lengths)


def test_resume_of_missing_file_starts_fresh(tmp_path: Path) -> None:
    path = tmp_path / "new.hdf5"
    w = DatasetWriter(path, make_meta(), resume=True)
    assert w.episodes == 0
    assert open_dataset(path).num_episodes == 0


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"seed": 8}, "seed=7.*seed=8"),
        ({"task": "coaster"}, "task="),
        ({"noise_augmented": False}, "noise_augmented="),
        ({"source": "kinesthetic", "teacher": "simulated"}, "source="),
        (
            {"config": {"reversal": {"dt": 0.2, "release_steps": 6}, "noise": [0.005, 0.5]}},
            "config differs at reversal.release_steps",
        ),
        ({"config": {"reversal": {"dt": 0.2, "release_steps": 5}}}, "config differs at noise"),
    ],
)
def test_resume_rejects_changed_settings(tmp_path: Path, changes: dict, match: str) -> None:
    path = tmp_path / "d.hdf5"
    write(path, 1)
    before = path.read_bytes()
    with pytest.raises(DatasetError, match=match):
        DatasetWriter(path, make_meta(**changes), resume=True)
    assert path.read_bytes() == before


def test_resume_accepts_equivalent_config(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    write(path, 1)
    # A tuple where the stored JSON has a list is the same setting.
    meta = make_meta(config={"noise": (0.005, 0.5), "reversal": {"release_steps": 5, "dt": 0.2}})
    assert DatasetWriter(path, meta, resume=True).episodes == 1


def test_nested_masks(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    w = DatasetWriter(path, make_meta())
    for i, placed in enumerate([True, False, True, True, True, True]):
        w.add_episode(episode(i, attrs={"placed": placed}))
    w.write_masks([1, 3, 5])
    w.write_masks([3])  # rewriting a mask replaces it
    with pytest.raises(DatasetError, match=r"\[1, 5\]"):
        w.write_masks([6])  # six demos, five of them placed
    r = open_dataset(path)
    assert {"1_demos", "3_demos", "5_demos"} <= set(r.masks)
    assert r.masks["3_demos"] == ("demo_0", "demo_2", "demo_3")  # the unplaced demo_1 left out
    for small, big in (("1_demos", "3_demos"), ("3_demos", "5_demos")):
        assert set(r.masks[small]) < set(r.masks[big])
    with h5py.File(path, "r") as f:
        raw = f["mask/5_demos"][()]
        assert raw.dtype.kind == "S"
        assert [s.decode() for s in raw] == [f"demo_{i}" for i in (0, 2, 3, 4, 5)]


def _bad_files(tmp_path: Path) -> list[Path]:
    text = tmp_path / "notes.hdf5"
    text.write_text("not hdf5\n")
    plain = tmp_path / "plain.hdf5"
    with h5py.File(plain, "w") as f:
        f.create_group("data").attrs["total"] = 3
    other = tmp_path / "other.hdf5"
    with h5py.File(other, "w") as f:
        f.create_group("data").attrs["format"] = "robomimic/0"
    good = tmp_path / "good.hdf5"
    write(good, 2)
    truncated = tmp_path / "truncated.hdf5"
    truncated.write_bytes(good.read_bytes()[:3000])
    return [tmp_path / "missing.hdf5", text, plain, other, truncated, tmp_path]


def test_non_datasets_give_one_line_dataset_error(tmp_path: Path) -> None:
    for path in _bad_files(tmp_path):
        with pytest.raises(DatasetError) as info:
            open_dataset(path)
        msg = str(info.value)
        assert msg.startswith(f"{path} is not a pvp-workbench dataset: "), msg
        assert "\n" not in msg
        with pytest.raises(DatasetError):
            summarize(path)


def test_resume_onto_non_dataset_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "notes.hdf5"
    path.write_text("hello\n")
    with pytest.raises(DatasetError, match="not a pvp-workbench dataset"):
        DatasetWriter(path, make_meta(), resume=True)
    assert path.read_text() == "hello\n"


def test_missing_folders_are_created_on_the_first_write(tmp_path: Path) -> None:
    path = tmp_path / "new" / "deeper" / "d.hdf5"
    writer = DatasetWriter(path, make_meta())
    assert path.is_file() and writer.episodes == 0


def test_unwritable_location_raises_output_error_and_creates_nothing(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError, match="is a file, not a directory"):
        DatasetWriter(blocker / "sub" / "d.hdf5", make_meta())
    with pytest.raises(OutputError, match="directory"):
        DatasetWriter(tmp_path, make_meta())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def _bad_episode(kind: str):
    actions, states, obs = episode_arrays(0)
    attrs: dict = {}
    extra_attrs: dict = {}
    if kind == "action_width":
        actions = actions[:, :6]
    elif kind == "states_steps":
        states = states[:-1]
    elif kind == "rgb_dtype":
        obs["wrist_rgb"] = obs["wrist_rgb"].astype(np.float32)
    elif kind == "rgb_size":
        obs["wrist_rgb"] = obs["wrist_rgb"][:, :64]
    elif kind == "missing_gripper":
        del obs["gripper"]
    elif kind == "ee_width":
        obs["ee_pose"] = obs["ee_pose"][:, :6]
    elif kind == "extra_steps":
        obs["depth"] = np.zeros((len(actions) + 1, 4))
    elif kind == "nan_action":
        actions = actions.copy()
        actions[0, 0] = np.nan
    elif kind == "reserved_attr":
        attrs = {"complete": True}
    elif kind == "attr_type":
        attrs = {"poses": [1, 2]}
    elif kind == "extra_attr_type":
        extra_attrs = {"seed": np.zeros(3)}
    elif kind == "extra_reserved_attr":
        extra_attrs = {"num_samples": 3}
    return actions, states, obs, attrs, extra_attrs


@pytest.mark.parametrize(
    "kind",
    [
        "action_width",
        "states_steps",
        "rgb_dtype",
        "rgb_size",
        "missing_gripper",
        "ee_width",
        "extra_steps",
        "nan_action",
        "reserved_attr",
        "attr_type",
        "extra_attr_type",
        "extra_reserved_attr",
    ],
)
def test_invalid_episode_leaves_file_untouched(tmp_path: Path, kind: str) -> None:
    path = tmp_path / "d.hdf5"
    w = write(path, 1)
    before = path.read_bytes()
    mtime = path.stat().st_mtime_ns
    actions, states, obs, attrs, extra_attrs = _bad_episode(kind)
    with pytest.raises(DatasetError):
        w.add_episode(EpisodeData(actions, states, obs, attrs), extra_attrs)
    assert path.read_bytes() == before
    assert path.stat().st_mtime_ns == mtime
    assert w.episodes == 1


def test_incomplete_demo_is_ignored_then_deleted_on_resume(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    write(path, 2)
    with h5py.File(path, "a") as f:  # what a crash mid-write leaves behind
        g = f["data"].create_group("demo_2")
        g.create_dataset("actions", data=np.full((9, 7), 99.0))
        g.attrs["num_samples"] = 9
    r = open_dataset(path)
    assert r.num_episodes == 2
    w = DatasetWriter(path, make_meta(), resume=True)
    assert w.episodes == 2
    w.add_episode(episode(2))
    r = open_dataset(path)
    assert r.lengths == (3, 4, 5)
    check_episode(r, 2)


def test_stack_frames_pads_with_first_frame() -> None:
    frames = np.stack([np.full((2, 3, 3), k, dtype=np.uint8) for k in range(6)])

    def order(stacked: np.ndarray) -> list[int]:
        return [int(stacked[0, 0, 3 * j]) for j in range(stacked.shape[-1] // 3)]

    assert stack_frames(frames, 0).shape == (2, 3, 12)
    assert stack_frames(frames, 0).dtype == np.uint8
    assert order(stack_frames(frames, 0)) == [0, 0, 0, 0]
    assert order(stack_frames(frames, 2)) == [0, 0, 1, 2]
    assert order(stack_frames(frames, 5)) == [2, 3, 4, 5]
    assert order(stack_frames(frames, 4, n=2)) == [3, 4]
    with pytest.raises(ValueError):
        stack_frames(frames, 6)


def write_placed(path: Path, placed: tuple[bool, ...]) -> DatasetWriter:
    w = DatasetWriter(path, make_meta())
    for i, ok in enumerate(placed):
        w.add_episode(episode(i, attrs={"placed": ok, "placed_in": "slot_3" if ok else ""}))
    return w


def test_summary(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    w = write_placed(path, (True, True, False, True))  # lengths 3, 4, 5, 6
    w.add_intervention()
    w.add_intervention()
    s = summarize(path)
    assert s.episodes == 4 and s.unplaced == 1
    assert s.total_samples == 18
    assert s.length_mean == pytest.approx(13.0 / 3.0)  # placed demos only: 3, 4, 6
    assert s.length_std == pytest.approx(math.sqrt(14.0 / 9.0))  # population std
    assert s.interventions == 2
    assert (s.source, s.teacher, s.task, s.noise_augmented) == ("pvp", "none", "plate_rack", True)
    text = format_summary(s)
    assert "3 placed, 1 unplaced" in text
    assert "length of placed demos 4.33 +- 1.25" in text
    assert "interventions 2" in text
    assert "plate_rack" in text


def test_a_summary_without_placed_demos_says_so_rather_than_a_zero_length(tmp_path: Path):
    path = tmp_path / "d.hdf5"
    write_placed(path, (False, False))
    text = format_summary(summarize(path))
    assert "0 placed, 2 unplaced" in text and "no placed demos" in text
    assert "+-" not in text


def test_reader_says_which_demos_placed(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    write_placed(path, (True, False, False, True))
    r = open_dataset(path)
    assert r.placed == (True, False, False, True)
    assert r.placed_indices() == (0, 3)
    assert r.episode(1).attrs["placed"] is False


def test_older_files_count_a_demo_with_a_recorded_target_as_placed(tmp_path: Path) -> None:
    # Written before the placed attribute: kinesthetic demos kept placed_in, PvP placed_target.
    path = tmp_path / "old.hdf5"
    attrs = (
        {"placed_in": "slot_3"},
        {"placed_in": ""},
        {"placed_target": "coaster"},
        {"placed_target": ""},
        {},
    )
    w = DatasetWriter(path, make_meta())
    for i, a in enumerate(attrs):
        w.add_episode(episode(i, attrs=a))
    r = open_dataset(path)
    assert r.placed == (True, False, True, False, False)
    assert r.placed_indices() == (0, 2)
    assert summarize(path).unplaced == 3


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"teacher": "human"}, r"\['none'\]"),
        ({"source": "kinesthetic", "teacher": "none"}, r"\['human', 'simulated'\]"),
        ({"source": "sim"}, "source must be one of"),
        ({"config": {"f": object()}}, "JSON-serialisable"),
        ({"seed": 1.5}, "seed must be an integer"),
        ({"task": ""}, "task must be"),
    ],
)
def test_meta_validation(changes: dict, match: str) -> None:
    with pytest.raises(DatasetError, match=match):
        make_meta(**changes)


def test_kinesthetic_meta_round_trips(tmp_path: Path) -> None:
    path = tmp_path / "k.hdf5"
    meta = make_meta(source="kinesthetic", teacher="simulated", noise_augmented=False)
    write(path, 1, meta=meta)
    assert open_dataset(path).meta == meta


CHILD = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, {tests!r})
    from test_dataset import episode, make_meta
    from pvp.dataset import DatasetWriter
    import h5py, numpy as np

    path, mode = sys.argv[1], sys.argv[2]
    w = DatasetWriter(path, make_meta())
    for i in range(1000):
        if mode == "partial" and i == 2:
            # Start demo_2 the way add_episode does, flush, and hang before completing it.
            with h5py.File(path, "a") as f:
                g = f["data"].create_group("demo_2")
                g.create_dataset("actions", data=np.zeros((4, 7)))
                f.flush()
                print("partial", flush=True)
                time.sleep(60)
        w.add_episode(episode(i, attrs={{"attempt": i}}))
        print(i, flush=True)
        time.sleep(0.3)
    """
)


def _run_and_kill(tmp_path: Path, mode: str, kill_after: str) -> Path:
    path = tmp_path / "crash.hdf5"
    script = tmp_path / "child.py"
    script.write_text(CHILD.format(tests=str(REPO / "tests")))
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = spawn(
        [sys.executable, str(script), str(path), mode],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=REPO,
    )
    try:
        seen = []
        assert proc.stdout is not None
        for line in proc.stdout:
            seen.append(line.strip())
            if seen[-1] == kill_after:
                break
        assert seen and seen[-1] == kill_after, (seen, proc.stderr.read() if proc.stderr else "")
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    return path


def test_sigkill_between_episodes_then_resume(tmp_path: Path) -> None:
    path = _run_and_kill(tmp_path, "loop", kill_after="2")
    r = open_dataset(path)
    assert r.num_episodes >= 3
    for i in range(r.num_episodes):
        check_episode(r, i)
        assert r.episode(i).attrs["attempt"] == i
    w = DatasetWriter(path, make_meta(), resume=True)
    for i in range(w.episodes, 6):
        w.add_episode(episode(i, attrs={"attempt": i}))
    r = open_dataset(path)
    assert r.num_episodes == 6
    for i in range(6):
        check_episode(r, i)
    with h5py.File(path, "r") as f:
        assert f["data"].attrs["total"] == sum(r.lengths)


def test_sigkill_mid_episode_then_resume(tmp_path: Path) -> None:
    path = _run_and_kill(tmp_path, "partial", kill_after="partial")
    r = open_dataset(path)
    assert r.num_episodes == 2
    for i in range(2):
        check_episode(r, i)
    w = DatasetWriter(path, make_meta(), resume=True)
    assert w.episodes == 2
    for i in range(2, 4):
        w.add_episode(episode(i, attrs={"attempt": i}))
    r = open_dataset(path)
    assert r.num_episodes == 4
    for i in range(4):
        check_episode(r, i)


def test_summary_counts_episodes_by_object_and_by_slot(tmp_path: Path) -> None:
    # PvP demos name their object "object", kinesthetic ones "plate"; a demo naming neither
    # (a file written before the slot was recorded) is left out of the counts.
    path = tmp_path / "d.hdf5"
    attrs = (
        {"object": "red_plate", "slot": "slot_10"},
        {"object": "green_plate", "slot": "slot_2"},
        {"plate": "red_plate", "slot": "slot_2"},
        {"object": "green_plate", "slot": "slot_10"},
        {"object": "red_plate"},
        {},
    )
    w = DatasetWriter(path, make_meta())
    for i, a in enumerate(attrs):
        w.add_episode(episode(i, attrs={"placed": True, **a}))
    r = open_dataset(path)
    assert r.objects == ("red_plate", "green_plate", "red_plate", "green_plate", "red_plate", "")
    assert r.slots == ("slot_10", "slot_2", "slot_2", "slot_10", "", "")
    s = summarize(path)
    assert dict(s.by_object) == {"green_plate": 2, "red_plate": 3}
    assert list(s.by_slot.items()) == [("slot_2", 2), ("slot_10", 2)]  # by number, not text
    text = format_summary(s)
    assert "episodes by object: green_plate 2, red_plate 3" in text
    assert "episodes by slot picked from: slot_2 2, slot_10 2" in text


def test_summary_of_a_file_without_objects_prints_no_counts(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    write_placed(path, (True, False))
    assert "episodes by" not in format_summary(summarize(path))
