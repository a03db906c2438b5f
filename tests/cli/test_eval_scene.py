"""``eval`` draws its starts in the scene the policy's data was recorded in, as policy.json
records it; ``--scene default`` draws them in the task's default scene. A stored scene whose
depth model is named ``gaussian`` is read as the ``pixel-noise`` model, and a policy trained
on it records the model by that name."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import h5py

from pvp.collection.config import CollectionConfig
from pvp.dataset import DatasetMeta
from pvp.policy.checkpoint import read_meta
from pvp.policy.train import train_policy
from pvp.sim.config import CameraConfig, DishRackConfig, SceneConfig
from pvp.sim.config_json import scene_from_json
from tests.policy.conftest import write_demos
from tests.policy.test_train import ci_spec
from workbench.cli import main

SIX_SLOTS = SceneConfig(task="dishrack", rack=DishRackConfig(num_slots=6))


def _six_slot_run(folder: Path, scene: SceneConfig = SIX_SLOTS, depth_model: str = "") -> Path:
    """A two-step policy on demos stored as recorded in ``scene`` (its depth model stored as
    ``depth_model`` when given)."""
    config = CollectionConfig(task="dishrack", scene=scene).to_json_dict()
    if depth_model:
        config["scene"]["camera"]["depth_model"] = depth_model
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


def test_a_policy_whose_data_names_the_pixel_noise_model_gaussian_rolls_out_in_its_scene(tmp_path):
    scene = dataclasses.replace(SIX_SLOTS, camera=CameraConfig(depth_model="pixel-noise"))
    run = _six_slot_run(tmp_path, scene, depth_model="gaussian")
    with h5py.File(tmp_path / "six.hdf5", "r") as f:  # the data keeps the name it was written with
        stored = json.loads(f["data"].attrs["config_json"])
    assert stored["scene"]["camera"]["depth_model"] == "gaussian"
    assert read_meta(run).scene["camera"]["depth_model"] == "pixel-noise"  # as read today
    assert scene_from_json(read_meta(run).scene) == scene
    out = tmp_path / "eval.json"
    argv = ["eval", "--ckpt", str(run), "--rollouts", "2", "--horizon", "1", "--scene", "data"]
    assert main([*argv, "--out", str(out)]) == 0
    assert [r["home"] for r in json.loads(out.read_text())["rollouts"]] == ["slot_0", "slot_2"]
