"""Contacts of a scene as if every body were awake: a sleeping body has none of its own."""

from __future__ import annotations

import mujoco


def awake_data(scene) -> mujoco.MjData:
    """A copy of the scene's data in the same state, every body awake, contacts computed."""
    m = scene.model
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, scene.get_state(), mujoco.mjtState.mjSTATE_INTEGRATION)
    mujoco.mj_forward(m, d)
    return d
