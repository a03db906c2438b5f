"""How far a plate can lean in its slot: the rack's geometry against the physics."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pvp.sim.config import DEFAULT_PLATES, DishRackConfig, SceneConfig
from pvp.sim.scene import build_scene
from pvp.sim.tableware import slot_max_lean


def _furthest_lean(rack: DishRackConfig, name: str) -> float:
    """Degrees from vertical the plate comes to rest at when tipped ever harder onto the
    tine across its slot; the most over the pushes."""
    scene = build_scene(SceneConfig(rack=rack))
    m, d = scene.model, scene.data
    spin = m.jnt_dofadr[m.joint(f"{name}_free").id] + 3  # about the plate's x, world x
    leans = []
    for rate in (4.0, 6.0, 8.0):
        scene.reset()
        d.qvel[spin] = rate  # rad/s, tipping the top towards -y
        for _ in range(int(1.5 / m.opt.timestep)):
            mujoco.mj_step(m, d)
        normal = scene.object_pose(name)[:3, 2]
        leans.append(np.degrees(np.arcsin(min(abs(normal[2]), 1.0))))
    return max(leans)


@pytest.mark.parametrize(("slots", "pitch"), [(10, 0.04), (4, 0.06)])
def test_the_slots_largest_lean_is_where_the_physics_lets_a_plate_rest(slots, pitch) -> None:
    # The thinnest rim (the red plate's) leans furthest, so the rack's figure is its.
    red = next(p for p in DEFAULT_PLATES if p.name == "red_plate")
    rack = DishRackConfig(num_slots=slots, slot_pitch=pitch, plates=(red,), plate_slots=(1,))
    predicted = np.degrees(slot_max_lean(rack))
    assert abs(_furthest_lean(rack, "red_plate") - predicted) < 1.5
    assert np.degrees(slot_max_lean(DishRackConfig(num_slots=slots, slot_pitch=pitch))) == (
        pytest.approx(predicted)
    )
