"""The project's one exception hierarchy.

Every error a user can cause derives from :class:`PvpError`; the CLI turns it into a one-line
message and exit code 2. Each message names the valid values or the fix.
"""


class PvpError(Exception):
    """Base class of every error the user can cause."""


class ConfigError(PvpError, ValueError):
    """A configuration value is out of range or not one of the valid choices."""


class UnknownObjectError(PvpError, KeyError):
    """A name or query matches no object in the scene."""

    def __str__(self) -> str:  # KeyError quotes its message; we want it plain.
        return str(self.args[0]) if self.args else ""


class OutputError(PvpError, OSError):
    """An output location cannot be written."""


class DatasetError(PvpError):
    """A file is not a dataset, or does not match the requested settings."""


class CheckpointError(PvpError):
    """A policy checkpoint is missing, damaged, or does not fit what is asked of it."""
