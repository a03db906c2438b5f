"""The study tabs' forms: filled in from the study their Out folder holds, so ctrl+r continues
it, and the Train tab's Rollouts is the comparison's own default for its preset."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from textual.widgets import Input, Select

from analysis.settings import DEFAULT_SCALES, compare_settings, sizes_settings
from analysis.sweep import SETTINGS_FILE
from tests.policy.conftest import write_demos
from tests.tui.conftest import drive, fill, wait_until
from workbench.tui.app import WorkbenchApp

DEMOS = [6, 5, 7, 6, 5, 6]


def _store(out: Path, settings) -> None:
    """What a study writes first into its folder: its settings (an interrupted study)."""
    out.mkdir()
    (out / SETTINGS_FILE).write_text(json.dumps(settings.to_json(), indent=1))


def _value(app: WorkbenchApp, field: str) -> str:
    return str(app.query_one(f"#{field}", Input | Select).value)


@drive
async def test_the_compare_form_shows_the_study_its_out_folder_holds(workdir: Path) -> None:
    write_demos(workdir / "pvp.hdf5", DEMOS)
    write_demos(workdir / "kin.hdf5", DEMOS, seed=1, source="kinesthetic")
    stored = compare_settings(
        sizes=(1, 3),
        seeds=2,
        rollouts=3,
        head="gaussian",
        preset="ci",
        pvp=str(workdir / "pvp.hdf5"),
        kinesthetic=str(workdir / "kin.hdf5"),
        horizon=7,
    )
    _store(workdir / "report", stored)
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()
        pane = app.query_one("#compare")
        await wait_until(pilot, lambda: _value(app, "compare-sizes") == "1,3", "the form")
        assert [_value(app, f"compare-{f}") for f in ("seeds", "rollouts", "preset")] == [
            "2",
            "3",
            "ci",
        ]
        assert [_value(app, f"compare-{f}") for f in ("policy", "pvp", "kin", "horizon")] == [
            "gaussian",
            "pvp.hdf5",
            "kin.hdf5",
            "7",
        ]
        fill(app, {"compare-workers": "1"})
        assert pane.read_request().settings == stored  # ctrl+r continues it


@drive
async def test_the_train_form_shows_its_study_and_rollouts_follow_the_preset(
    workdir: Path,
) -> None:
    data = workdir / "pvp.hdf5"
    write_demos(data, DEMOS)
    stored = sizes_settings(str(data), "pvp", "dishrack", False, (2, 4), 1, 5, preset="ci")
    _store(workdir / "sweep", stored)
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()
        await pilot.press("f5")
        assert _value(app, "train-rollouts") == str(DEFAULT_SCALES["cpu"].rollouts)
        preset = app.query_one("#train-preset", Select)
        preset.value = "ci"
        await wait_until(
            pilot,
            lambda: _value(app, "train-rollouts") == str(DEFAULT_SCALES["ci"].rollouts),
            "the ci preset's rollouts",
        )
        fill(app, {"train-rollouts": "9"})
        preset.value = "quick"
        await pilot.pause(0.2)
        assert _value(app, "train-rollouts") == "9"  # typed: kept
        out = app.query_one("#train-out", Input)
        out.value = "sweep"
        out.focus()
        await pilot.press("enter")
        await wait_until(pilot, lambda: _value(app, "train-sizes") == "2,4", "the stored study")
        await pilot.pause(0.2)
        assert [_value(app, f"train-{f}") for f in ("rollouts", "preset", "data")] == [
            "5",
            "ci",
            "pvp.hdf5",
        ]
        fill(app, {"train-workers": "1"})
        assert app.query_one("#train").read_request().settings == stored


@drive
async def test_settings_the_form_cannot_show_leave_the_app_running(workdir: Path) -> None:
    edited = compare_settings(sizes=(1, 3), seeds=2, rollouts=3, preset="ci").to_json()
    edited["preset"] = "turbo"  # by hand: no such preset
    (workdir / "report").mkdir()
    (workdir / "report" / SETTINGS_FILE).write_text(json.dumps(edited))
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()
        status = app.query_one("#compare .status")
        await wait_until(pilot, lambda: "unfinished study" in str(status.render()), "the study")
        assert _value(app, "compare-preset") == "cpu"  # the choice it could not take


@drive
async def test_ctrl_r_reruns_a_command_line_study_with_what_the_form_has_no_field_for(
    workdir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(workdir)  # where the command ran: it stores --pvp as typed, relative
    write_demos(workdir / "pvp.hdf5", DEMOS)
    write_demos(workdir / "kin.hdf5", DEMOS, seed=1, source="kinesthetic")
    # pvp-workbench compare --sizes 1,3 --seeds 1 --rollouts 2 --preset ci --pvp pvp.hdf5
    #   --kinesthetic kin.hdf5 --mode likeliest --seed 3 --chunk 2 --component mean
    stored = compare_settings(
        sizes=(1, 3),
        seeds=1,
        rollouts=2,
        preset="ci",
        pvp="pvp.hdf5",
        kinesthetic="kin.hdf5",
        mode="likeliest",
        seed=3,
        chunk=2,
        component="mean",
    )
    _store(workdir / "report", stored)
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()
        await pilot.press("f6")
        pane = app.query_one("#compare")
        status = app.query_one("#compare .status")
        await wait_until(pilot, lambda: "unfinished study" in str(status.render()), "the study")
        flags = "--mode likeliest --seed 3 --chunk 2 --component mean"
        assert f"ctrl+r keeps its {flags}" in str(status.render())
        fill(app, {"compare-workers": "1"})
        # What ctrl+r runs, past the engine's check that the folder holds this very study.
        assert pane.read_request().settings == stored

        # Another folder holds no study: a new one, of the defaults.
        fill(app, {"compare-out": "another"})
        fresh = pane.read_request().settings
        defaults = compare_settings(pvp=str(workdir / "pvp.hdf5"))
        assert (fresh.mode, fresh.seed, fresh.chunk, fresh.component) == (
            defaults.mode,
            defaults.seed,
            defaults.chunk,
            defaults.component,
        )
        assert fresh.datasets[0].given == str(workdir / "pvp.hdf5")
