"""``--depth-model`` reaches the scene camera of ``collect`` and ``ablate robustness`` and is
stored with every other setting."""

from __future__ import annotations

import pytest

from pvp.collection import ablation, run
from pvp.collection.ablation import AblationRow
from pvp.collection.run import RunStats
from workbench.cli import main


@pytest.mark.parametrize("model", ["ideal", "pixel-noise", "stereo"])
def test_ablate_robustness_measures_with_the_named_model(monkeypatch, tmp_path, model) -> None:
    seen = []

    def measured(cfg, episodes, on_cycle=None, executor=None, ablations=()):
        seen.append(cfg.scene.camera.depth_model)
        return [AblationRow("naive", episodes, 0, 0, 0, episodes, 10.0, 0.0)]

    monkeypatch.setattr(ablation, "run_robustness", measured)
    out = tmp_path / "abl"
    argv = ["ablate", "robustness", "--episodes", "2", "--out", str(out), "--depth-model", model]
    assert main(argv) == 0
    assert seen == [model]
    assert f"depth model {model}," in (out / "robustness.md").read_text()


def test_ablate_robustness_defaults_to_the_stereo_model(monkeypatch, tmp_path) -> None:
    seen = []

    def measured(cfg, episodes, on_cycle=None, executor=None, ablations=()):
        seen.append((cfg.scene.camera.depth_model, ablations))
        return [AblationRow("naive", episodes, 0, 0, 0, episodes, 10.0, 0.0)]

    monkeypatch.setattr(ablation, "run_robustness", measured)
    assert main(["ablate", "robustness", "--episodes", "1", "--out", str(tmp_path / "a")]) == 0
    assert seen == [("stereo", ("naive", "ccg", "ccg+tr"))]  # and every variant


def test_collect_stores_the_depth_model_with_its_settings(monkeypatch, tmp_path) -> None:
    stored = []

    def collected(cfg, episodes, out, resume, on_cycle=None, on_start=None, executor=None):
        stored.append(cfg.to_json_dict())  # what the dataset's config attribute holds
        return RunStats(episodes=episodes)

    monkeypatch.setattr(run, "collect", collected)
    out = tmp_path / "c.hdf5"
    argv = ["collect", "--episodes", "1", "--out", str(out), "--depth-model", "pixel-noise"]
    assert main(argv) == 0
    camera = stored[0]["scene"]["camera"]
    assert camera["depth_model"] == "pixel-noise" and camera["stereo"]["baseline"] == 0.05
