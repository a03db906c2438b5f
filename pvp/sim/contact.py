"""Geometric questions about a running scene that MuJoCo answers: distances, velocities.

The placement test (:mod:`pvp.placement`) asks them by body name and never calls MuJoCo.
"""

from __future__ import annotations

import mujoco
import numpy as np

from pvp.sim.scene import Scene


def colliding_geoms(model: mujoco.MjModel, body: int) -> list[int]:
    """The geoms of body ``body`` that take part in collisions."""
    return [
        g
        for g in range(model.ngeom)
        if model.geom_bodyid[g] == body and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]


def bodies_within(scene: Scene, a: str, b: str, within: float) -> bool:
    """Whether a colliding geom of body ``a`` lies within ``within`` (m) of one of body ``b``.

    Measured between the geoms, not read from the contacts: two bodies at rest against each
    other sleep, and a sleeping body has no contacts.
    """
    m, d = scene.model, scene.data
    ga, gb = (colliding_geoms(m, m.body(name).id) for name in (a, b))
    return any(mujoco.mj_geomDistance(m, d, i, j, within, None) < within for i in ga for j in gb)


def body_velocity(scene: Scene, name: str) -> np.ndarray:
    """Body ``name``'s velocity (6,) at its centre of mass, world frame: angular, then linear."""
    vel = np.zeros(6)
    body = scene.model.body(name).id
    mujoco.mj_objectVelocity(scene.model, scene.data, mujoco.mjtObj.mjOBJ_BODY, body, vel, 0)
    return vel
