"""Shared fixtures: one dish-rack scene per module (building and settling it takes ~0.5 s)."""

from __future__ import annotations

import pytest

import pvp  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from pvp.collection.cycle import Collector
from pvp.seeding import SeedTree
from pvp.sim.robot import SimRobot
from teleop.start import teaching_collector


@pytest.fixture(scope="module")
def collector() -> Collector:
    """The default dish-rack scene with the sensors teaching starts are picked up with."""
    with teaching_collector(SeedTree(0).teaching()) as world:
        yield world


@pytest.fixture(scope="module")
def robot(collector) -> SimRobot:
    """The collector's robot; tests reset it as they need."""
    return collector.robot
