"""The Compare tab: ``pvp-workbench compare`` from a form, PvP against kinesthetic demos
across dataset sizes and seeds, with its progress, results, chart and report."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import Input, Select, Static

from analysis.settings import MAX_ROLLOUTS, MAX_SEEDS, MAX_SIZE, StudySettings
from pvp.policy.config import DEFAULT_HEAD, HEADS, PRESETS
from workbench.tui.forms import (
    FieldError,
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


class ComparePane(StudyPane):
    """The comparison's settings; ctrl+r runs it, Esc stops it keeping the finished runs."""

    BINDINGS = [Binding("ctrl+r", "compare", "Compare", tooltip="Run the comparison")]
    FIELDS = {
        "--sizes": "Sizes",
        "--seeds": "Seeds",
        "--rollouts": "Rollouts",
        "--preset": "Preset",
        "--policy": "Policy",
        "--pvp": "PvP",
        "--kinesthetic": "Kinesth.",
        "--horizon": "Horizon",
        "--workers": "Workers",
        "--out": "Out",
    }

    def __init__(self) -> None:
        super().__init__("Compare", "f6", id="compare", study="compare", verb="compare")

    def compose(self) -> ComposeResult:
        with Horizontal(classes="columns"):
            with Vertical(classes="form"):
                yield field_row("Sizes", text_input("compare-sizes", "", "preset's, e.g. 8,16"))
                yield field_row("Seeds", text_input("compare-seeds", "", "preset's"))
                yield field_row("Rollouts", text_input("compare-rollouts", "", "preset's"))
                yield field_row("Preset", choice_field("compare-preset", PRESETS, "cpu"))
                yield field_row("Policy", choice_field("compare-policy", HEADS, DEFAULT_HEAD))
                yield field_row("PvP", text_input("compare-pvp", "", "empty: collect"))
                yield field_row("Kinesth.", text_input("compare-kin", "", "empty: simulated"))
                yield field_row("Horizon", text_input("compare-horizon", "100", "policy steps"))
                yield field_row("Workers", text_input("compare-workers", "", "one per core"))
                yield field_row("Out", text_input("compare-out", "report", "folder"))
                yield Static("", classes="form-error")
                yield Static("ctrl+r compares PvP with kinesthetic demos", classes="status")
            with Vertical(classes="side"):
                yield from self.compose_side()

    def action_compare(self) -> None:
        """Run the comparison on a worker thread."""
        self.start_study()

    # ----- form --------------------------------------------------------------------------------
    def fill_form(self, settings: dict[str, Any]) -> None:
        pvp, kin = (spec["given"] for spec in settings["datasets"])
        root = self.app.workdir
        self.set_fields(
            {
                "sizes": ",".join(str(n) for n in settings["sizes"]),
                "seeds": str(settings["seeds"]),
                "rollouts": str(settings["rollouts"]),
                "preset": str(settings["preset"]),
                "policy": str(settings["arms"][0]["head"]),
                "pvp": "" if pvp is None else shown_path(Path(pvp), root),
                "kin": "" if kin is None else shown_path(Path(kin), root),
                "horizon": str(settings["horizon"]),
            }
        )

    def read_request(self) -> StudyRequest:
        from analysis.settings import compare_settings

        value = lambda name: self.query_one(f"#compare-{name}", Input).value.strip()  # noqa: E731
        choice = lambda name: str(self.query_one(f"#compare-{name}", Select).value)  # noqa: E731
        optional = lambda name, label, hi: (  # noqa: E731
            parse_int(f"compare-{name}", value(name), label, 1, hi) if value(name) else None
        )
        sizes = (
            parse_sizes("compare-sizes", value("sizes"), hi=MAX_SIZE) if value("sizes") else None
        )
        given = {name: self._given(name) for name in ("pvp", "kin")}
        out = self.out_path()
        spelled = {name: self._spelled(out, i, given[name]) for i, name in enumerate(given)}
        preset = choice("preset")
        settings = compare_settings(
            sizes=sizes,
            seeds=optional("seeds", "seeds", MAX_SEEDS),
            rollouts=optional("rollouts", "rollouts", MAX_ROLLOUTS),
            head=choice("policy"),
            preset=preset,
            pvp=spelled["pvp"],
            kinesthetic=spelled["kin"],
            horizon=parse_int("compare-horizon", value("horizon"), "horizon", 1, 10_000),
            **self.kept(out),
        )
        workers = parse_workers("compare-workers", value("workers"), preset)
        self._check_given(settings, given)
        self.check_out(settings, out)
        return StudyRequest(settings, out, workers)

    def _spelled(self, out: Path, index: int, path: Path | None) -> str | None:
        return None if path is None else self.given(out, index, path)

    def _given(self, name: str) -> Path | None:
        text = self.query_one(f"#compare-{name}", Input).value.strip()
        return None if not text else parse_path(f"compare-{name}", text, name, self.app.workdir)

    def _check_given(self, settings: StudySettings, given: dict[str, Path | None]) -> None:
        from analysis.data import check_given
        from pvp.errors import DatasetError

        for name, spec in zip(("pvp", "kin"), settings.datasets, strict=True):
            path = given[name]
            if path is None:
                continue
            field = f"compare-{name}"
            check_placed(field, path, max(settings.sizes), shown_path(path, self.app.workdir))
            try:
                check_given(spec, settings.task, max(settings.sizes))
            except DatasetError as exc:
                raise FieldError(field, str(exc)) from None
