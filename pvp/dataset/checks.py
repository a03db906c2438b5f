"""Whether a run may resume a file: the settings it was written with against this run's."""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path
from typing import Any

from pvp.dataset.schema import DatasetMeta
from pvp.errors import DatasetError


def _json_attr(value: Any) -> Any:
    return json.loads(json.dumps(value))


def _diff_config(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted paths where two JSON values differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for key in sorted(set(a) | set(b)):
            sub = f"{prefix}.{key}" if prefix else str(key)
            if key not in a or key not in b:
                out.append(sub)
            else:
                out.extend(_diff_config(a[key], b[key], sub))
        return out
    return [] if a == b else [prefix or "<root>"]


def check_same_meta(path: Path, stored: DatasetMeta, wanted: DatasetMeta) -> None:
    for fld in fields(DatasetMeta):
        old, new = getattr(stored, fld.name), getattr(wanted, fld.name)
        if fld.name == "config":
            keys = _diff_config(old, _json_attr(new))
            if keys:
                raise DatasetError(
                    f"cannot resume {path}: its config differs at {', '.join(keys[:5])}; "
                    "rerun with the same settings or choose another --out"
                )
        elif old != new:
            raise DatasetError(
                f"cannot resume {path}: it was written with {fld.name}={old!r}, this run has "
                f"{fld.name}={new!r}; rerun with the same settings or choose another --out"
            )
