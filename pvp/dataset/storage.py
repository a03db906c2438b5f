"""Writing one demo group: its arrays (images as chunks compressed once), ``complete`` last."""

from __future__ import annotations

import zlib
from collections.abc import Mapping

import h5py
import numpy as np

from pvp.dataset.attrs import EpisodeAttrs
from pvp.dataset.episode import EpisodeData

METADATA_BYTES = 1 << 20  # room for HDF5's metadata of one write: about 40 kB, with margin
_GZIP_LEVEL = 4  # h5py's default for "gzip"


def is_image(arr: np.ndarray) -> bool:
    return arr.ndim == 4 and arr.dtype == np.uint8


def compressed_frames(episode: EpisodeData) -> dict[str, list[bytes]]:
    """Every image observation's frames, each deflated as HDF5's gzip filter stores a chunk
    (zlib at h5py's level 4): compressed once, both to size the write and to write it."""
    return {
        key: [zlib.compress(frame.tobytes(), _GZIP_LEVEL) for frame in arr]
        for key, arr in episode.obs.items()
        if is_image(arr)
    }


def episode_bytes(episode: EpisodeData, frames: Mapping[str, list[bytes]]) -> int:
    """The bytes writing ``episode`` adds, plus room for HDF5's metadata: its images as
    ``frames`` holds them compressed, the other arrays as they are."""
    size = METADATA_BYTES
    for key, arr in (
        ("actions", episode.actions),
        ("states", episode.states),
        *episode.obs.items(),
    ):
        if key in frames and is_image(arr):
            size += sum(len(frame) for frame in frames[key])
        else:
            size += int(arr.nbytes)
    return size


def write_demo(
    f: h5py.File,
    name: str,
    episode: EpisodeData,
    attrs: EpisodeAttrs,
    frames: Mapping[str, list[bytes]],
) -> None:
    """Write one demo group into an open file; ``complete`` last, so a crash mid-way leaves a
    demo readers ignore. A failure leaves at most such a partial demo.

    Images go in as the already compressed chunks of ``frames``, one per frame, under the
    gzip filter that reads them back."""
    data = f["data"]
    if name in data:  # left by an earlier failed add_episode in this session
        del data[name]
    g = data.create_group(name)
    g.create_dataset("actions", data=episode.actions)
    g.create_dataset("states", data=episode.states)
    og = g.create_group("obs")
    for key, arr in episode.obs.items():
        if is_image(arr):  # one chunk per frame
            images = og.create_dataset(
                key,
                shape=arr.shape,
                dtype=arr.dtype,
                chunks=(1, *arr.shape[1:]),
                compression="gzip",
                compression_opts=_GZIP_LEVEL,
            )
            origin = (0,) * (arr.ndim - 1)
            for i, chunk in enumerate(frames[key]):
                images.id.write_direct_chunk((i, *origin), chunk)
        else:
            og.create_dataset(key, data=arr)
    g.attrs["num_samples"] = episode.num_samples
    for key, value in attrs.items():  # in the order given: HDF5 stores them so
        g.attrs[key] = value
    f.flush()
    g.attrs["complete"] = True  # last: marks the demo as whole
    data.attrs["total"] = int(data.attrs["total"]) + episode.num_samples
