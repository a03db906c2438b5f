"""A rack's planner: the approach limit follows how far its slots let a plate lean."""

from __future__ import annotations

import numpy as np
import pytest

from pvp.collection.config import CollectionConfig
from pvp.grasping.planner import PlannerConfig, dishrack_planner
from pvp.sim.config import DishRackConfig, SceneConfig
from pvp.sim.tableware import slot_max_lean


def test_the_default_rack_keeps_the_planner_it_was_tuned_on() -> None:
    assert dishrack_planner(DishRackConfig()) == PlannerConfig()
    assert CollectionConfig().planner == PlannerConfig()
    narrow = DishRackConfig(num_slots=12, slot_pitch=0.03)
    assert slot_max_lean(narrow) < slot_max_lean(DishRackConfig())
    assert dishrack_planner(narrow) == PlannerConfig()  # never narrower than 20 degrees


def test_wide_slots_widen_the_approach_limit_by_the_further_lean() -> None:
    # In 60 mm slots a plate can rest 24 degrees from vertical: past a 20 degree limit no
    # approach lies in its plane, so no grasp's pads lie square on its faces.
    wide = DishRackConfig(num_slots=4, slot_pitch=0.06)
    further = np.degrees(slot_max_lean(wide) - slot_max_lean(DishRackConfig()))
    assert further > 8.0
    limit = dishrack_planner(wide).sampler.max_approach_angle_deg
    assert limit == pytest.approx(20.0 + further)
    cfg = CollectionConfig(scene=SceneConfig(rack=wide))
    assert cfg.planner.sampler.max_approach_angle_deg == pytest.approx(limit)
