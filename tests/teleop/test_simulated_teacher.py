"""The simulated teacher: varied demo lengths from its motion, failures counted, params valid."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from pvp.dataset import DatasetMeta, DatasetWriter, open_dataset, summarize
from pvp.errors import ConfigError
from pvp.seeding import SeedTree
from teleop.errors import TeachingError
from teleop.simulated_teacher import SimulatedTeacher, TeacherParams, collect_simulated


def test_params_validate() -> None:
    with pytest.raises(ConfigError):
        TeacherParams(start_pause=(1.0, 0.5))
    with pytest.raises(ConfigError):
        TeacherParams(early_release_prob=1.5)


def test_collection_lengths_vary_and_failures_are_counted(bundle, tmp_path, monkeypatch):
    monkeypatch.setattr(bundle, "cfg", dataclasses.replace(bundle.cfg, schedule="round-robin"))
    path = tmp_path / "kin.hdf5"
    meta = DatasetMeta("kinesthetic", "simulated", "dishrack", False, 7, {})
    writer = DatasetWriter(path, meta)
    teacher = SeedTree(7).teaching().teacher
    stats = collect_simulated(bundle, writer, 2, teacher)
    assert stats.saved == 2
    summary = summarize(path)
    assert summary.teacher == "simulated" and summary.episodes == 2
    assert summary.interventions == stats.failed
    assert summary.unplaced == 0  # only placed demos are kept
    assert open_dataset(path).episode(0).attrs["placed"] is True
    # Round-robin: the starts take the plates in turn, each from its slot.
    assert open_dataset(path).objects == ("green_plate", "blue_plate")
    assert open_dataset(path).slots == ("slot_0", "slot_3")
    lengths = open_dataset(path).lengths
    assert lengths == stats.lengths
    # Lengths come from how the teacher moves: they differ demo to demo (no padding constant)
    # and sit in the range of the paper's kinesthetic demos (41.66 +- 5.69 steps).
    assert len(set(lengths)) > 1
    assert 25 <= np.mean(lengths) <= 60
    # Every demo ends with the gripper open, after at least one closed step.
    for i in range(2):
        actions = open_dataset(path).episode(i).actions
        assert actions[0, 6] == 1.0 and actions[-1, 6] == 0.0


def test_failed_placements_in_a_row_stop_the_teacher_with_its_demos_kept(
    bundle, tmp_path, monkeypatch
) -> None:
    def never_lets_go(self, session, start):  # carries the plate off the rack, still held
        session.start_recording()
        beside = session.target.copy()
        beside[:3, 3] += (0.0, -0.35, -0.2)  # past the rack's end and down: over the table
        session.set_target(beside)
        session.advance(1.5)
        return session.stop_recording()

    monkeypatch.setattr(SimulatedTeacher, "demonstrate", never_lets_go)
    path = tmp_path / "kin.hdf5"
    writer = DatasetWriter(path, DatasetMeta("kinesthetic", "simulated", "dishrack", False, 0, {}))
    teacher = SeedTree(0).teaching().teacher
    with pytest.raises(TeachingError, match="stopped after 2 failed attempts in a row") as info:
        collect_simulated(bundle, writer, 3, teacher, max_failed_in_a_row=2)
    assert "placement: " in str(info.value) and f"{path} keeps 0 demos" in str(info.value)
    assert open_dataset(path).interventions == 2


def test_a_demonstration_the_physics_cannot_step_is_discarded_and_teaching_goes_on(
    bundle, tmp_path, monkeypatch
) -> None:
    calls = []

    def overflows_once(self, session, start):
        calls.append(1)
        if len(calls) == 1:
            raise mujoco.FatalError("mj_stackAlloc: out of memory, stack overflow")
        return real(self, session, start)

    real = SimulatedTeacher.demonstrate
    monkeypatch.setattr(SimulatedTeacher, "demonstrate", overflows_once)
    path = tmp_path / "kin.hdf5"
    writer = DatasetWriter(path, DatasetMeta("kinesthetic", "simulated", "dishrack", False, 3, {}))
    stats = collect_simulated(bundle, writer, 1, SeedTree(3).teaching().teacher)
    assert stats.saved == 1 and stats.failed >= 1 and len(calls) == stats.saved + stats.failed
    assert open_dataset(path).interventions == stats.failed
