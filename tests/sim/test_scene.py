"""Scenes: plates settle and stay in their slots, configs validate, table objects sit in place."""

import mujoco
import numpy as np
import pytest

from pvp.errors import ConfigError, PhysicsFailure, UnknownObjectError
from pvp.sim import scene as scene_module
from pvp.sim.arrangement import shift_plates
from pvp.sim.config import DEFAULT_PLATES, DishRackConfig, PhysicsConfig, PlateSpec, SceneConfig
from pvp.sim.placement import placement_status
from pvp.sim.robot import SimRobot
from pvp.sim.scene import build_scene, physics_failure_reason, physics_guard
from pvp.sim.tableware import PLATE_BAND_WIDTH
from tests.awake import awake_data


def _deepest_penetration(scene) -> float:
    d = awake_data(scene)  # plates at rest sleep, without contacts
    return -min([0.0, *(float(d.contact.dist[i]) for i in range(d.ncon))])


def test_every_plate_stays_in_its_slot_for_five_seconds():
    scene = build_scene()
    robot = SimRobot(scene)
    start = {n: scene.object_pose(n)[:3, 3].copy() for n in scene.objects}
    worst_penetration = 0.0
    for _ in range(50):
        robot.wait(0.1)
        worst_penetration = max(worst_penetration, _deepest_penetration(scene))
    for name, slot in zip(scene.objects, scene.config.rack.plate_slots, strict=True):
        drift = np.linalg.norm(scene.object_pose(name)[:3, 3] - start[name])
        assert drift < 0.002, f"{name} drifted {drift * 1e3:.2f} mm"
        status = placement_status(scene, name)
        assert status.success and status.target == f"slot_{slot}"
    assert worst_penetration < 0.002  # soft contacts, but nothing passes through


def test_plates_lean_against_a_tine_like_real_plates():
    scene = build_scene()
    for name in scene.objects:
        tilt = np.degrees(np.arccos(abs(scene.object_pose(name)[1, 2])))
        assert 3.0 < tilt < 20.0, f"{name} leans {tilt:.1f} deg"


def test_a_plate_released_above_an_empty_slot_settles_into_it():
    scene = build_scene()
    robot = SimRobot(scene)
    m, d = scene.model, scene.data
    adr = m.jnt_qposadr[m.joint("green_plate_free").id]
    target = scene.slots[4]  # empty in the default layout (plates in 0, 3, 6, 9)
    d.qpos[adr + 1] = target.center[1]
    d.qpos[adr + 2] += 0.03  # 3 cm above its resting height
    d.qpos[adr + 3 : adr + 7] = [np.cos(-np.pi / 4), np.sin(-np.pi / 4), 0, 0]  # upright
    d.qvel[:] = 0
    mujoco.mj_forward(m, d)
    assert not placement_status(scene, "green_plate").success  # hanging above the rails
    robot.wait(2.0)
    status = placement_status(scene, "green_plate")
    assert status.success and status.target == target.name


def test_plates_differ_in_diameter_mass_friction_and_colour():
    specs = DEFAULT_PLATES
    for attr in ("diameter", "mass", "friction", "colour"):
        assert len({getattr(p, attr) for p in specs}) >= 3
    scene = build_scene()
    m = scene.model
    masses = {n: m.body_mass[m.body(n).id] for n in scene.objects}
    assert masses == pytest.approx({p.name: p.mass for p in specs})
    assert {o.colour for o in scene.objects.values()} >= {"green", "blue", "red", "wheat-straw"}


def test_rack_is_generated_from_its_config():
    scene = build_scene(
        SceneConfig(rack=DishRackConfig(num_slots=5, plates=DEFAULT_PLATES[:2], plate_slots=(0, 4)))
    )
    assert len(scene.slots) == 5
    tines = [scene.model.geom(i).name for i in range(scene.model.ngeom)]
    assert sum(n.startswith("rack_tine_front") for n in tines) == 6
    pitch = np.diff([s.center[1] for s in scene.slots])
    np.testing.assert_allclose(pitch, scene.config.rack.slot_pitch)
    assert list(scene.objects) == ["green_plate", "blue_plate"]


def test_table_scene_starts_with_bowl_on_plate_and_cup_on_coaster():
    scene = build_scene(SceneConfig(task="table"))
    SimRobot(scene).wait(1.0)
    assert placement_status(scene, "bowl").target == "dinner_plate"
    assert placement_status(scene, "cup").target == "coaster"
    categories = {n: o.category for n, o in scene.objects.items()}
    assert categories == {
        "bowl": "bowl",
        "cup": "cup",
        "dinner_plate": "plate",
        "coaster": "coaster",
    }


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: SceneConfig(task="kitchen"), "valid tasks are dishrack, table"),
        (lambda: DishRackConfig(num_slots=-1), "positive integer"),
        (lambda: DishRackConfig(plate_slots=(0, 2, 5, 10)), "valid slots are 0..9"),
        (lambda: PlateSpec("x", "red", (1, 0, 0, 1), diameter=0.5), "diameter must be in"),
    ],
)
def test_bad_configs_name_the_valid_values(make, message):
    with pytest.raises(ConfigError, match=message):
        make()


def test_unknown_object_lists_the_scene():
    scene = build_scene()
    with pytest.raises(UnknownObjectError, match="green_plate, blue_plate"):
        scene.object("teapot")


def _inside_plate_geom(model: mujoco.MjModel, body: int, point: np.ndarray) -> bool:
    """Whether ``point`` (plate body frame) lies inside one of the plate's collision geoms."""
    for g in np.flatnonzero(model.geom_bodyid == body):
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[g])
        local = rot.reshape(3, 3).T @ (point - model.geom_pos[g])
        size = model.geom_size[g]
        kind = model.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_BOX and np.all(np.abs(local) <= size):
            return True
        if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            along = np.clip(local[2], -size[1], size[1])
            if np.linalg.norm(local - [0.0, 0.0, along]) <= size[0]:
                return True
        in_disc = np.hypot(local[0], local[1]) <= size[0] and abs(local[2]) <= size[1]
        if kind == mujoco.mjtGeom.mjGEOM_CYLINDER and in_disc:
            return True
    return False


def test_the_band_the_pads_grip_has_no_holes():
    # Just beneath either face, every point of the band lies inside the plate: a gap between
    # band boxes lets a fingertip slide into the plate and jam there.
    scene = build_scene()
    model = scene.model
    for plate in scene.config.rack.plates:
        ring = plate.diameter / 2 - plate.rim_radius
        depth = plate.rim_radius * 0.98 - 0.0005
        body = model.body(plate.name).id
        holes = [
            (r, phi)
            for r in np.linspace(ring - PLATE_BAND_WIDTH + 0.001, ring, 12)
            for phi in np.linspace(0.0, 2 * np.pi, 480, endpoint=False)
            for z in (depth, -depth)
            if not _inside_plate_geom(model, body, np.array([r * np.cos(phi), r * np.sin(phi), z]))
        ]
        assert not holes, f"{plate.name}: {len(holes)} holes, e.g. r, phi = {holes[0]}"


def _plate_trees(scene) -> list[int]:
    m = scene.model
    return [int(m.body_treeid[m.body(name).id]) for name in scene.objects]


def test_plates_at_rest_sleep_and_the_arm_never_does() -> None:
    for sleep, asleep in ((True, True), (False, False)):
        scene = build_scene(SceneConfig(physics=PhysicsConfig(sleep=sleep)))
        robot = SimRobot(scene)
        robot.hold_current_pose()
        robot.wait(1.0)
        d = scene.data
        assert all((d.tree_asleep[t] >= 0) == asleep for t in _plate_trees(scene))
        arm = int(scene.model.body_treeid[scene.model.body("hand").id])
        assert d.tree_asleep[arm] < 0  # awake


def test_a_sleeping_plate_moved_along_the_rack_stands_where_it_was_put() -> None:
    scene = build_scene()
    robot = SimRobot(scene)
    robot.hold_current_pose()
    robot.wait(1.0)  # asleep
    before = scene.object_pose("green_plate")[:3, 3].copy()
    shift_plates(scene, {"green_plate": 0.04})  # from slot 0 to slot 1
    robot.wait(0.5)
    moved = scene.object_pose("green_plate")[:3, 3] - before
    assert moved[1] == pytest.approx(0.04, abs=0.005)
    assert placement_status(scene, "green_plate").target == "slot_1"


def test_two_plates_lying_on_each_other_keep_their_contacts():
    # A plate dropped onto another one on the table (a rollout gone wrong) touches it at
    # hundreds of primitive pairs; an arena too small for them drops every constraint, and
    # the plates sink through each other and the table.
    scene = build_scene()
    m, d = scene.model, scene.data
    lower, upper = list(scene.objects)[:2]
    for k, name in enumerate((lower, upper)):
        joint = m.body(name).jntadr[0]
        adr, dof = m.jnt_qposadr[joint], m.jnt_dofadr[joint]
        d.qpos[adr : adr + 7] = [0.45, 0.0, 0.05 + 0.012 * k, 1.0, 0.0, 0.0, 0.0]
        d.qvel[dof : dof + 6] = 0.0
    most = 0
    for _ in range(500):
        mujoco.mj_step(m, d)
        most = max(most, d.nefc)
    assert d.warning[mujoco.mjtWarning.mjWARN_CNSTRFULL].number == 0
    assert most > 1000  # the case the arena is sized for
    assert d.body(upper).xpos[2] > d.body(lower).xpos[2]
    assert min(d.body(lower).xpos[2], d.body(upper).xpos[2]) > 0.0  # nothing fell through


def _pile_two_plates(scene) -> None:
    m, d = scene.model, scene.data
    for k, name in enumerate(list(scene.objects)[:2]):
        joint = m.body(name).jntadr[0]
        adr, dof = m.jnt_qposadr[joint], m.jnt_dofadr[joint]
        d.qpos[adr : adr + 7] = [0.45, 0.0, 0.05 + 0.012 * k, 1.0, 0.0, 0.0, 0.0]
        d.qvel[dof : dof + 6] = 0.0


def test_a_scene_that_overflowed_its_arena_steps_on_as_new_after_a_reset(monkeypatch):
    # 21 MB holds two piled plates' constraints but not the solver's stack beside them, so
    # MuJoCo stops with a FatalError and leaves its stack marked: the data is broken until
    # a reset (mj_resetData) clears it.
    monkeypatch.setattr(scene_module, "ARENA_BYTES", 21 * 2**20)
    scene, fresh = build_scene(), build_scene()
    _pile_two_plates(scene)
    with pytest.raises(mujoco.FatalError, match="stack"):
        for _ in range(200):
            mujoco.mj_step(scene.model, scene.data)
    assert scene.data.pstack > 0
    reason = physics_failure_reason(mujoco.FatalError("mj_stackAlloc: out of memory\n nefc = 9"))
    assert reason == "physics failure: mj_stackAlloc: out of memory"
    scene.reset()
    for s in (scene, fresh):
        for _ in range(300):
            mujoco.mj_step(s.model, s.data)
    np.testing.assert_array_equal(scene.data.qpos, fresh.data.qpos)


def test_physics_guard_names_the_projects_error_with_its_one_line_reason() -> None:
    failure = r"^physics failure: mj_stackAlloc: out of memory$"
    with pytest.raises(PhysicsFailure, match=failure), physics_guard():
        raise mujoco.FatalError("mj_stackAlloc: out of memory\n nefc = 9")
    with physics_guard():  # a block MuJoCo finishes passes through untouched
        pass
