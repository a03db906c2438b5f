"""Shared fixtures: one dish-rack scene per module (building and settling it takes ~0.5 s)."""

from __future__ import annotations

import pytest

import pvp  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from pvp.collection.bundle import SimBundle
from pvp.seeding import SeedTree
from pvp.sim.robot import SimRobot
from teleop.start import teaching_bundle


@pytest.fixture(scope="module")
def bundle() -> SimBundle:
    """The default dish-rack scene with the sensors teaching starts are picked up with."""
    with teaching_bundle(SeedTree(0).teaching()) as bundle:
        yield bundle


@pytest.fixture(scope="module")
def robot(bundle) -> SimRobot:
    """The bundle's robot; tests reset it as they need."""
    return bundle.robot
