"""``train`` names the loss its head trains on: a mixture's NLL, the flow head's own loss."""

from __future__ import annotations

import pytest

from pvp.policy.checkpoint import read_meta
from pvp.policy.config import loss_name
from tests.policy.conftest import write_demos
from workbench.cli import main


@pytest.mark.parametrize(
    ("head", "named", "not_named"), [("flow", "flow loss", "NLL"), ("gmm", "NLL", "flow")]
)
def test_the_summary_line_names_the_heads_loss(tmp_path, capsys, head, named, not_named):
    data = write_demos(tmp_path / "d.hdf5", [6, 5, 7, 6])
    args = ["train", "--data", str(data), "--demos", "3", "--preset", "ci", "--steps", "4"]
    assert main([*args, "--policy", head, "--out", str(tmp_path / "run")]) == 0
    summary = capsys.readouterr().out.strip().splitlines()[-1]
    assert f"training {named} " in summary and f"validation {named} " in summary
    assert not_named not in summary
    assert loss_name(read_meta(tmp_path / "run").spec.network.head) == named
