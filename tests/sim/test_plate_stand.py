"""The plate stand: one plate starts on the table beside the rack, resting still, its slot free."""

import mujoco
import numpy as np
import pytest

from pvp.errors import ConfigError
from pvp.placement import MAX_REST_SPEED
from pvp.sim.config import DEFAULT_PLATES, DishRackConfig, PlateStandConfig, SceneConfig
from pvp.sim.placement import bodies_touch, placement_status
from pvp.sim.robot import SimRobot
from pvp.sim.scene import build_scene

PLATES = [p.name for p in DEFAULT_PLATES]


def _bodies_touching(scene, name: str) -> set[str]:
    """Names of the bodies an object touches (measured: bodies at rest sleep, contactless)."""
    m = scene.model
    names = {m.body(b).name for b in range(1, m.nbody)} - {name}
    return {b for b in names if bodies_touch(scene, name, b)}


def _speed(scene, name: str) -> float:
    vel = np.zeros(6)
    body = scene.model.body(name).id
    mujoco.mj_objectVelocity(scene.model, scene.data, mujoco.mjtObj.mjOBJ_BODY, body, vel, 0)
    return float(np.linalg.norm(vel[3:]))


@pytest.mark.parametrize("name", PLATES)
def test_a_plate_on_the_stand_rests_still_on_it_and_leaves_its_slot_free(name):
    scene = build_scene(SceneConfig(rack=DishRackConfig(table_plate=name)))
    robot = SimRobot(scene)
    robot.wait(2.0)  # beyond the build's settling: it must stay put on its own
    settled = scene.object_pose(name)
    robot.wait(2.0)
    drift = np.linalg.norm(scene.object_pose(name)[:3, 3] - settled[:3, 3])
    assert drift < 0.001, f"{name} crept {drift * 1e3:.2f} mm on the stand"
    assert _speed(scene, name) < MAX_REST_SPEED / 10
    assert _bodies_touching(scene, name) == {"plate_stand"}  # not the rack, not the table
    lean = np.degrees(np.arccos(abs(scene.object_pose(name)[1, 2])))
    assert 9.0 < lean < 15.0, f"{name} leans {lean:.1f} deg (stand made for 12)"
    # The placement test does not take the stand for a slot; the other plates stay in theirs.
    assert not placement_status(scene, name).success
    cfg = scene.config.rack
    targets = {placement_status(scene, p.name).target for p in cfg.plates if p.name != name}
    own = f"slot_{cfg.plate_slots[PLATES.index(name)]}"
    assert own not in targets and len(targets) == len(PLATES) - 1


def test_the_default_scene_has_no_stand():
    scene = build_scene()
    bodies = {scene.model.body(i).name for i in range(scene.model.nbody)}
    assert "plate_stand" not in bodies and scene.stand is None
    with_stand = build_scene(SceneConfig(rack=DishRackConfig(table_plate="red_plate")))
    assert with_stand.stand is not None
    # The stand is fixed: the two scenes' states have the same layout.
    assert with_stand.model.nq == scene.model.nq and with_stand.model.nv == scene.model.nv


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: DishRackConfig(table_plate="teapot"), "choose one of green_plate, blue_plate"),
        (
            lambda: DishRackConfig(table_plate="red_plate", stand=PlateStandConfig((0.52, -0.2))),
            "within 5 cm of the rack",
        ),
        (
            lambda: DishRackConfig(table_plate="red_plate", stand=PlateStandConfig((0.9, -0.5))),
            "out of reach",
        ),
        (lambda: PlateStandConfig(lean_deg=30.0), "lean_deg must be in"),
        (
            lambda: SceneConfig(task="table", rack=DishRackConfig(table_plate="red_plate")),
            "the table task has no plate stand",
        ),
    ],
)
def test_bad_stand_configs_say_what_to_change(make, message):
    with pytest.raises(ConfigError, match=message) as err:
        make()
    assert "\n" not in str(err.value)
