"""A scene config back from the JSON a dataset or a checkpoint stores it as.

``dataclasses.asdict`` turns a :class:`~pvp.sim.config.SceneConfig` into plain JSON data
(tuples become lists, nested configs dicts); :func:`scene_from_json` rebuilds the typed config
from its field types, so every check of the configs runs again on what was read. A stored
depth model named in :data:`pvp.renames.STORED_DEPTH_MODELS` reads as the model it names.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, Literal, Union

from pvp.errors import ConfigError
from pvp.renames import current_scene_json
from pvp.sim.config import SceneConfig


def _value(kind: Any, value: Any, where: str) -> Any:
    """``value`` as the type ``kind`` of a config field."""
    origin = typing.get_origin(kind)
    if dataclasses.is_dataclass(kind):
        return _rebuild(kind, value, where)
    if origin in (Union, types.UnionType):
        if value is None:
            return None
        (inner,) = [a for a in typing.get_args(kind) if a is not type(None)]
        return _value(inner, value, where)
    if origin is tuple:
        args = typing.get_args(kind)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_value(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"the scene setting {where} must hold {len(args)} values")
        pairs = enumerate(zip(args, value, strict=True))
        return tuple(_value(a, v, f"{where}[{i}]") for i, (a, v) in pairs)
    if origin is Literal or kind in (int, float, str, bool):
        return value
    raise ConfigError(f"cannot read the scene setting {where} ({kind})")


def _rebuild(cls: type, data: Any, where: str) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(f"the scene setting {where} must be a mapping, got {data!r}")
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise ConfigError(f"unknown scene setting {where}.{unknown[0]}")
    hints = typing.get_type_hints(cls)
    return cls(**{k: _value(hints[k], v, f"{where}.{k}") for k, v in data.items()})


def scene_from_json(data: dict[str, Any]) -> SceneConfig:
    """The scene stored as ``data`` (settings it does not name take their defaults).

    Raises:
        ConfigError: An unknown setting, or one the configs refuse.
    """
    return _rebuild(SceneConfig, current_scene_json(data), "scene")
