"""A run whose cycles keep failing stops: one line, exit 2, the finished episodes kept.

Before, a set-up that could never collect (a query whose objects the camera never sees as
graspable) added an intervention per cycle for ever.
"""

from __future__ import annotations

import dataclasses

import pytest

from pvp.collection.bundle import SimBundle
from pvp.collection.config import CollectionConfig
from pvp.collection.cycle import PvPCycle
from pvp.collection.result import CycleResult
from pvp.collection.run import MAX_FAILED_IN_A_ROW, collect
from pvp.dataset import DatasetWriter, open_dataset
from pvp.errors import StalledError
from pvp.executor import LocalPool
from pvp.grasping.planner import PlannerConfig
from workbench.cli import main

NEVER_STOPS = 5 * MAX_FAILED_IN_A_ROW  # cycles after which a run is taken to run for ever


def test_a_run_that_can_never_grasp_stops_and_counts_its_failures(tmp_path) -> None:
    # Every point of the scene camera's cloud is below 5 m, so no grasp is ever planned.
    blind = dataclasses.replace(PlannerConfig(), min_height=5.0)
    out = tmp_path / "blind.hdf5"
    with pytest.raises(StalledError, match="3 failed cycles in a row") as info:
        collect(CollectionConfig(planner=blind), 2, out, max_failed_in_a_row=3)
    assert "does not see" in str(info.value) and "keeps 0 episodes" in str(info.value)
    reader = open_dataset(out)
    assert reader.num_episodes == 0 and reader.interventions == 0  # the scene was in order


def test_a_run_on_workers_that_can_never_grasp_stops_too(tmp_path) -> None:
    blind = dataclasses.replace(PlannerConfig(), min_height=5.0)
    out = tmp_path / "blind.hdf5"
    with LocalPool(2) as pool, pytest.raises(StalledError, match="3 failed cycles in a row"):
        collect(CollectionConfig(planner=blind), 20, out, max_failed_in_a_row=3, executor=pool)
    assert open_dataset(out).interventions == 0


def _fail_after(successes: int, monkeypatch) -> list[int]:
    """PvP cycles: real until ``successes`` succeeded, then failures that never end."""
    real = PvPCycle.run_cycle
    calls = [0, 0]  # successes, cycles

    def run_cycle(self) -> CycleResult:
        calls[1] += 1
        assert calls[1] < NEVER_STOPS, "the run did not stop"
        if calls[0] < successes:
            result = real(self)
            calls[0] += result.outcome == "success"
            return result
        return CycleResult("intervention", "plate tilted 90 deg from upright", calls[1])

    monkeypatch.setattr(PvPCycle, "run_cycle", run_cycle)
    return calls


def test_collect_stops_keeps_the_finished_episode_and_resumes(tmp_path, capsys, monkeypatch):
    out = tmp_path / "stalled.hdf5"
    _fail_after(1, monkeypatch)
    assert main(["collect", "--episodes", "3", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"stopped after {MAX_FAILED_IN_A_ROW} failed cycles in a row" in err
    assert "plate tilted 90 deg from upright" in err and "keeps 1 episode;" in err
    reader = open_dataset(out)
    assert reader.num_episodes == 1 and reader.interventions == MAX_FAILED_IN_A_ROW
    reader.episode(0)
    writer = DatasetWriter(out, reader.meta, resume=True)  # resumable, after the kept one
    assert writer.episodes == 1 and writer.next_index == 1


def test_ablate_stops_and_writes_nothing(tmp_path, capsys, monkeypatch) -> None:
    out = tmp_path / "abl"
    _fail_after(0, monkeypatch)
    # One worker: the patched cycle lives in this process only.
    args = ["ablate", "robustness", "--episodes", "2", "--workers", "1", "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "failed cycles in a row" in err and "naive variant" in err
    assert not out.exists()


def test_a_variant_that_stalls_keeps_its_row_and_the_others_finish(tmp_path, capsys, monkeypatch):
    real = PvPCycle.run_cycle
    tries = [0]

    def run_cycle(self) -> CycleResult:
        if self.cfg.ablation != "ccg+tr":
            return real(self)
        tries[0] += 1
        assert tries[0] < NEVER_STOPS, "the run did not stop"
        return CycleResult("intervention", "plate tilted 90 deg from upright", tries[0])

    monkeypatch.setattr(PvPCycle, "run_cycle", run_cycle)
    out = tmp_path / "abl"
    args = ["ablate", "robustness", "--episodes", "2", "--workers", "1", "--out", str(out)]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert f"the ccg+tr variant stopped after {MAX_FAILED_IN_A_ROW} failed cycles" in err
    report = (out / "robustness.md").read_text()
    assert "| naive | 2 |" in report and "| ccg | 2 |" in report
    assert f"| ccg+tr | 0 | {MAX_FAILED_IN_A_ROW} |" in report
    assert "The ccg+tr variant stopped after" in report and (out / "robustness.png").exists()


def test_a_scan_without_a_grasp_names_the_object_it_was_for() -> None:
    # The interventions list showed an empty object for such cycles.
    blind = dataclasses.replace(PlannerConfig(), min_height=5.0)
    with SimBundle(CollectionConfig(planner=blind)) as bundle:
        result = PvPCycle(bundle).run_cycle()  # round-robin: the first plate's turn
    assert result.outcome == "miss" and result.reason.startswith("no grasp")
    assert result.object_name == "green_plate"
