"""The Train tab: one dataset's policies across sizes and seeds, evaluated on shared held-out
starts, as a ``sizes`` study of :mod:`analysis.sweep` (the engine ``compare`` runs)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import Input, Select, Static

from analysis.settings import DEFAULT_SCALES, MAX_ROLLOUTS, MAX_SEEDS, MAX_SIZE
from pvp.policy.config import DEFAULT_HEAD, HEADS, PRESETS
from workbench.tui.forms import (
    choice_field,
    field_row,
    parse_int,
    parse_path,
    parse_sizes,
    shown_path,
    text_input,
)
from workbench.tui.study_pane import StudyPane, check_placed, parse_workers
from workbench.tui.study_work import StudyRequest


class TrainPane(StudyPane):
    """Dataset, sizes, seeds, preset and policy; ctrl+r trains and evaluates them all."""

    BINDINGS = [
        Binding("ctrl+r", "train", "Train and evaluate", tooltip="Run the sweep"),
    ]
    FIELDS = {
        "--data": "Data",
        "--sizes": "Sizes",
        "--seeds": "Seeds",
        "--preset": "Preset",
        "--policy": "Policy",
        "--rollouts": "Rollouts",
        "--horizon": "Horizon",
        "--workers": "Workers",
        "--out": "Out",
    }

    def __init__(self) -> None:
        super().__init__("Train", "f5", id="train", study="sizes", verb="train")

    def compose(self) -> ComposeResult:
        with Horizontal(classes="columns"):
            with Vertical(classes="form"):
                yield field_row("Data", text_input("train-data", "data/pvp.hdf5", "file.hdf5"))
                yield field_row("Sizes", text_input("train-sizes", "8,16", "e.g. 8,16,32"))
                yield field_row("Seeds", text_input("train-seeds", "1", "seeds per size"))
                yield field_row("Preset", choice_field("train-preset", PRESETS, "cpu"))
                yield field_row("Policy", choice_field("train-policy", HEADS, DEFAULT_HEAD))
                rollouts = str(DEFAULT_SCALES["cpu"].rollouts)
                yield field_row("Rollouts", text_input("train-rollouts", rollouts, "per policy"))
                yield field_row("Horizon", text_input("train-horizon", "100", "policy steps"))
                yield field_row("Workers", text_input("train-workers", "", "one per core"))
                yield field_row("Out", text_input("train-out", "train", "folder"))
                yield Static("", classes="form-error")
                yield Static("ctrl+r trains and evaluates every size and seed", classes="status")
            with Vertical(classes="side"):
                yield from self.compose_side()

    def action_train(self) -> None:
        """Train and evaluate every size and seed on a worker thread."""
        self.start_study()

    # ----- form --------------------------------------------------------------------------------
    @on(Select.Changed, "#train-preset")
    def _preset_changed(self, event: Select.Changed) -> None:
        # Rollouts follows the preset's default (compare's) unless someone typed another.
        field = self.query_one("#train-rollouts", Input)
        if field.value in {str(scale.rollouts) for scale in DEFAULT_SCALES.values()}:
            field.value = str(DEFAULT_SCALES[str(event.value)].rollouts)

    def fill_form(self, settings: dict[str, Any]) -> None:
        (data,) = settings["datasets"]
        self.set_fields(
            {
                "data": shown_path(Path(data["given"]), self.app.workdir),
                "sizes": ",".join(str(n) for n in settings["sizes"]),
                "seeds": str(settings["seeds"]),
                "preset": str(settings["preset"]),
                "policy": str(settings["arms"][0]["head"]),
                "rollouts": str(settings["rollouts"]),
                "horizon": str(settings["horizon"]),
            }
        )

    def read_request(self) -> StudyRequest:
        from analysis.settings import sizes_settings
        from pvp.dataset import open_dataset

        value = lambda name: self.query_one(f"#train-{name}", Input).value  # noqa: E731
        choice = lambda name: str(self.query_one(f"#train-{name}", Select).value)  # noqa: E731
        root = self.app.workdir
        data = parse_path("train-data", value("data"), "data", root)
        sizes = parse_sizes("train-sizes", value("sizes"), hi=MAX_SIZE)
        check_placed("train-data", data, sizes[-1], shown_path(data, root))
        meta = open_dataset(data).meta
        preset = choice("preset")
        out = self.out_path()
        settings = sizes_settings(
            self.given(out, 0, data),
            meta.source,
            meta.task,
            meta.noise_augmented,
            sizes=sizes,
            seeds=parse_int("train-seeds", value("seeds"), "seeds", 1, MAX_SEEDS),
            rollouts=parse_int("train-rollouts", value("rollouts"), "rollouts", 1, MAX_ROLLOUTS),
            head=choice("policy"),
            preset=preset,
            horizon=parse_int("train-horizon", value("horizon"), "horizon", 1, 10_000),
            **self.kept(out),
        )
        workers = parse_workers("train-workers", value("workers"), preset)
        self.check_out(settings, out)
        return StudyRequest(settings, out, workers)
