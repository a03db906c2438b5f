"""Rollout videos: the wrist view the policy acts on beside the overview camera, as MP4."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from pvp.errors import OutputError
from pvp.sim.scene import Scene
from pvp.sim.sensors import OverviewCamera

VIDEO_HEIGHT = 240


class RolloutVideo:
    """Writes one frame per policy step: the wrist frame (scaled up) and the overview.

    Use as a context manager; :meth:`add` is the rollout's ``on_frame`` hook.
    """

    def __init__(self, path: Path, scene: Scene, fps: float = 5.0) -> None:
        self.path = Path(path)
        self._overview = OverviewCamera(scene, 320, VIDEO_HEIGHT)
        size = (VIDEO_HEIGHT + 320, VIDEO_HEIGHT)
        self._writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
        if not self._writer.isOpened():
            self._overview.close()
            raise OutputError(f"cannot write the video {self.path}")
        self.frames = 0

    def add(self, wrist: np.ndarray) -> None:
        """Append the current scene with the wrist frame the policy is about to act on."""
        big = cv2.resize(wrist, (VIDEO_HEIGHT, VIDEO_HEIGHT), interpolation=cv2.INTER_NEAREST)
        both = np.concatenate([big, self._overview.rgb()], axis=1)
        self._writer.write(cv2.cvtColor(both, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> None:
        """Finish the file and free the renderer."""
        self._writer.release()
        self._overview.close()

    def __enter__(self) -> RolloutVideo:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
