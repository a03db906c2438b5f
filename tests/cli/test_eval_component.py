"""``eval --component``: the mixture component rule reaches the rollouts' chunk execution."""

from __future__ import annotations

import argparse

import pytest

from pvp.policy.config import ChunkExecution
from workbench.cli import evaluate, main


def _parse(*extra: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    evaluate.register(parser.add_subparsers())
    return parser.parse_args(["eval", "--ckpt", "run", *extra])


@pytest.mark.parametrize("rule", ["drawn", "nearest", "first"])
def test_the_component_rule_is_the_evaluations_chunk_execution(rule):
    settings = evaluate._settings(_parse("--component", rule, "--chunking", "receding"))
    assert settings.chunking == ChunkExecution("receding", component=rule)


def test_without_the_option_eval_takes_the_default_rule():
    assert evaluate._settings(_parse()).chunking == ChunkExecution()


def test_an_unknown_component_rule_exits_2_naming_the_choices(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["eval", "--ckpt", "run", "--component", "sticky"])
    assert stop.value.code == 2
    assert "nearest" in capsys.readouterr().err
