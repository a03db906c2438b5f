"""The project's one exception hierarchy.

Every error the project raises derives from :class:`PvpError`; the CLI turns it into a
one-line message and exit code 2. Each message names the valid values or the fix. Each also
derives from the built-in error of its kind (``ValueError``, ``KeyError``...), so code that
catches the built-in one keeps working.
"""


class PvpError(Exception):
    """Base class of the project's errors."""


class ConfigError(PvpError, ValueError):
    """A configuration value is out of range or not one of the valid choices."""


class UnknownObjectError(PvpError, KeyError):
    """A name or query matches no object in the scene."""

    def __str__(self) -> str:  # KeyError quotes its message; we want it plain.
        return str(self.args[0]) if self.args else ""


class ArrayError(PvpError, ValueError):
    """An array argument has the wrong shape, or holds values it may not (NaN, unsorted)."""


class OutputError(PvpError, OSError):
    """An output location cannot be written."""


class DatasetError(PvpError):
    """A file is not a dataset, or does not match the requested settings."""


class CheckpointError(PvpError):
    """A policy checkpoint is missing, damaged, or does not fit what is asked of it."""


class DivergedError(PvpError, ArithmeticError):
    """Training met a loss or weights that are not finite (the message says what was kept)."""


class StalledError(PvpError, RuntimeError):
    """A run stopped because its attempts kept failing (the message says what was kept)."""


class SimulationError(PvpError, RuntimeError):
    """The simulation cannot run as it is set up (the message says what to change)."""


class PhysicsFailure(SimulationError):
    """MuJoCo could not step an episode (its message is the one line a run reports).

    A rollout counts it as its own failure mode; the next reset recovers the world.
    """
