"""The cpu preset's step count grows with the training demos past those it is sized for: 64
for the mixture and the Gaussian, 32 for the flow head."""

from __future__ import annotations

import dataclasses

import pytest

from pvp.errors import ConfigError
from pvp.policy.checkpoint import RunSpec
from pvp.policy.config import TrainConfig, preset, steps_for_demos, to_json_dict, train_from_json
from pvp.policy.sources import DataPart
from workbench.cli import build_parser


def _spec(demos: int, train: TrainConfig | None = None, head: str = "gmm") -> RunSpec:
    chosen = preset("cpu", head)
    return RunSpec((DataPart("pvp.hdf5", demos),), "cpu", chosen.network, train or chosen.train)


@pytest.mark.parametrize(("demos", "steps"), [(8, 1500), (32, 1500), (64, 1500), (128, 3000)])
def test_a_cpu_run_takes_1500_steps_up_to_64_demos_and_proportionally_more_past_them(demos, steps):
    spec = _spec(demos)
    assert spec.train.steps == steps
    assert spec.train.steps_sized_for == 0  # resolved: the record says what the run takes


@pytest.mark.parametrize(("demos", "steps"), [(8, 1500), (32, 1500), (64, 3000), (128, 6000)])
def test_a_cpu_flow_run_takes_1500_steps_up_to_32_demos_and_proportionally_more_past_them(
    demos, steps
):
    assert _spec(demos, head="flow").train.steps == steps


def test_a_count_between_rounds_up():
    assert steps_for_demos(preset("cpu", "gmm").train, 100).steps == 2344  # ceil(1500 * 100 / 64)


def test_resolving_twice_changes_nothing_and_the_record_reads_back_the_same():
    spec = _spec(128)
    again = RunSpec(spec.data, spec.preset, spec.network, spec.train)
    assert again.train == spec.train
    assert train_from_json(to_json_dict(spec.train)) == spec.train


def test_without_the_rule_the_steps_are_the_steps():
    fixed = dataclasses.replace(preset("cpu", "gmm").train, steps_sized_for=0)
    assert _spec(512, fixed).train.steps == 1500
    assert _spec(512, preset("ci").train).train.steps == preset("ci").train.steps


def test_an_explicit_steps_option_holds_whatever_the_demos():
    from workbench.cli.train import _spec as cli_spec

    args = build_parser().parse_args(
        ["train", "--data", "pvp.hdf5", "--demos", "128", "--steps", "700", "--out", "r"]
    )
    assert cli_spec(args).train.steps == 700
    args = build_parser().parse_args(
        ["train", "--data", "pvp.hdf5", "--demos", "128", "--out", "r"]
    )
    assert cli_spec(args).network.head == "flow"
    assert cli_spec(args).train.steps == 6000


def test_a_negative_size_is_refused():
    with pytest.raises(ConfigError, match="steps_sized_for"):
        TrainConfig(steps_sized_for=-1)
