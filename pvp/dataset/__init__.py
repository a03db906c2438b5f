"""One HDF5 dataset format for PvP and kinesthetic demonstrations, in robomimic's layout.

Layout::

    data                      attrs: format, source, teacher, task, noise_augmented, seed,
                                     config_json, versions_json, env_args, total, interventions
    data/demo_<i>             attrs: num_samples, complete, placed, <episode attrs>
        actions     (T, 7)    float64  [dx, dy, dz, rx, ry, rz, gripper]
        states      (T, S)    float64  full simulator state per step
        obs/wrist_rgb (T, 128, 128, 3) uint8   single frames; see :func:`stack_frames`
        obs/ee_pose (T, 7)    float64  position + quaternion (w, x, y, z)
        obs/gripper (T, 1)    float64
        obs/expert  (T, 1)    bool     corrections only: True where the corrector acted
        obs/<extra> (T, ...)
    mask/<key>                byte strings: demo names; robomimic's filter keys, kept up to
                              date by the writer (:mod:`pvp.filter_keys`)

Crash safety: the file is opened, written and closed once per episode, so a crash (even
SIGKILL) between episodes leaves a valid file. Within an episode ``complete=True`` is set
last; a demo without it is a crash mid-write, ignored by readers and deleted on resume.

``placed`` (bool) says whether the demo ended with its object in a valid target
(:mod:`pvp.placement`); every writer of demos sets it. In files written before it existed, a
demo counts as placed when its ``placed_in`` or ``placed_target`` attribute names a target.

The package's parts, each importing only those listed before it:
:mod:`~pvp.dataset.schema` (the format and :class:`DatasetMeta`), :mod:`~pvp.dataset.attrs`
(a demo's attributes, :class:`EpisodeAttrs`), :mod:`~pvp.dataset.episode` (the records
written and read back), :mod:`~pvp.dataset.hdf5` (opening a file), :mod:`~pvp.dataset.scan`
(which demos are whole, and their attributes), :mod:`~pvp.dataset.checks` (whether a run
may resume a file), :mod:`~pvp.dataset.disk` (room and permissions),
:mod:`~pvp.dataset.storage` (one demo group), :mod:`~pvp.dataset.writer`,
:mod:`~pvp.dataset.reader` and :mod:`~pvp.dataset.summary`.
"""

from pvp.dataset.attrs import EpisodeAttrs
from pvp.dataset.episode import Episode, EpisodeData, stack_frames
from pvp.dataset.hdf5 import READ_LOCK_WAIT_SECONDS
from pvp.dataset.reader import DatasetReader, open_dataset
from pvp.dataset.schema import (
    EXPERT_OBS,
    FORMAT,
    IMAGE_SHAPE,
    REQUIRED_OBS,
    TAKEOVER_ATTR,
    AttrValue,
    DatasetMeta,
    Source,
    package_versions,
)
from pvp.dataset.summary import DatasetSummary, format_summary, summarize
from pvp.dataset.writer import LOCK_WAIT_SECONDS, DatasetWriter

__all__ = [
    "EXPERT_OBS",
    "FORMAT",
    "IMAGE_SHAPE",
    "LOCK_WAIT_SECONDS",
    "READ_LOCK_WAIT_SECONDS",
    "REQUIRED_OBS",
    "TAKEOVER_ATTR",
    "AttrValue",
    "DatasetMeta",
    "DatasetReader",
    "DatasetSummary",
    "DatasetWriter",
    "Episode",
    "EpisodeAttrs",
    "EpisodeData",
    "Source",
    "format_summary",
    "open_dataset",
    "package_versions",
    "stack_frames",
    "summarize",
]
