"""``eval`` draws its starts in the scene the policy's data was recorded in, as policy.json
records it; ``--scene default`` draws them in the task's default scene."""

from __future__ import annotations

import json
from pathlib import Path

from pvp.collection.config import CollectionConfig
from pvp.dataset import DatasetMeta
from pvp.policy.checkpoint import read_meta
from pvp.policy.train import train_policy
from pvp.sim.config import DishRackConfig, SceneConfig
from pvp.sim.config_json import scene_from_json
from tests.policy.conftest import write_demos
from tests.policy.test_train import ci_spec
from workbench.cli import main

SIX_SLOTS = SceneConfig(task="dishrack", rack=DishRackConfig(num_slots=6))


def _six_slot_run(folder: Path) -> Path:
    config = CollectionConfig(task="dishrack", scene=SIX_SLOTS).to_json_dict()
    meta = DatasetMeta("pvp", "none", "dishrack", True, 0, config)
    data = write_demos(folder / "six.hdf5", [6, 5, 7], meta=meta)
    run = folder / "run"
    train_policy(ci_spec(data, 2, steps=2), run, device="cpu")
    return run


def test_eval_rolls_out_in_the_scene_of_the_policys_data(tmp_path):
    run = _six_slot_run(tmp_path)
    assert scene_from_json(read_meta(run).scene) == SIX_SLOTS
    homes = {}
    for scene in ("data", "default"):
        out = tmp_path / f"{scene}.json"
        argv = ["eval", "--ckpt", str(run), "--rollouts", "2", "--horizon", "1"]
        assert main([*argv, "--scene", scene, "--out", str(out)]) == 0
        result = json.loads(out.read_text())
        assert result["settings"]["scene"] == scene
        homes[scene] = [r["home"] for r in result["rollouts"]]
    # The second start holds the blue plate: slot 2 of 6 spread plates, slot 3 of 10.
    assert homes == {"data": ["slot_0", "slot_2"], "default": ["slot_0", "slot_3"]}
