"""Names stored data may hold for settings the code now names otherwise.

Datasets and checkpoints keep the settings they were written with; reading one spells those
settings as today's configs do, so that a resume or an evaluation compares like with like.
"""

from __future__ import annotations

from typing import Any

# Depth-model names a stored scene may hold: "gaussian" is the per-pixel noise model.
STORED_DEPTH_MODELS: dict[str, str] = {"gaussian": "pixel-noise"}


def current_scene_json(data: Any) -> Any:
    """A stored scene's JSON with every older name read as today's (anything else as given)."""
    camera = data.get("camera") if isinstance(data, dict) else None
    model = camera.get("depth_model") if isinstance(camera, dict) else None
    if isinstance(model, str) and model in STORED_DEPTH_MODELS:
        return data | {"camera": camera | {"depth_model": STORED_DEPTH_MODELS[model]}}
    return data


def current_config_json(config: Any) -> Any:
    """A stored run config (a dataset's ``config``) with its scene read as today's."""
    if isinstance(config, dict) and "scene" in config:
        return config | {"scene": current_scene_json(config["scene"])}
    return config
