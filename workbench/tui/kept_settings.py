"""What a study tab's ctrl+r keeps of the study its output folder holds beyond the form.

The command line sets a study's ``--mode``, ``--seed``, ``--chunk`` and ``--component``, which
the forms have no field for, and stores a given file's path as it was typed. A rerun from the
form takes those from the stored settings, so that it is the same study and continues it.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from analysis.settings import StudySettings

UNFIELDED = ("mode", "seed", "chunk", "component")  # settings no form field shows
_DEFAULTS = {f.name: f.default for f in dataclasses.fields(StudySettings)}


def unfielded(stored: dict[str, Any]) -> dict[str, Any]:
    """The stored settings' values of :data:`UNFIELDED` (those it holds)."""
    return {name: stored[name] for name in UNFIELDED if name in stored}


def as_flags(kept: dict[str, Any]) -> str:
    """The kept values that differ from the defaults, as the command line spells them
    (``--seed 3 --chunk 4``); empty when all are the defaults."""
    return " ".join(f"--{name} {value}" for name, value in kept.items() if value != _DEFAULTS[name])


def given_as_stored(path: Path, stored: str | None) -> str:
    """A given file's path as the stored study spells it when both name the same file (the
    command line keeps a relative path as typed), else the form's path."""
    if stored is not None and Path(stored).resolve() == path.resolve():
        return stored
    return str(path)
