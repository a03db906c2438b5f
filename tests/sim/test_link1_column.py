"""Link 1's column: drawn between the base and the shoulder, invisible to the physics."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import pvp.sim.panda as panda
from pvp.sim.panda import TORQUE_LIMITS
from pvp.sim.scene import build_scene

FIELDS = ("geom_type", "geom_size", "geom_pos", "geom_quat", "geom_friction", "geom_solref")


@pytest.fixture(scope="module")
def scenes():
    """The scene as built, and the same scene built without the column."""
    with_column = build_scene()
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(panda, "_add_link1_column", lambda spec: None)
        without = build_scene()
    return with_column, without


def _colliding(model: mujoco.MjModel) -> dict[str, tuple]:
    """Every geom that can touch something, by name, with what decides its contacts."""
    out = {}
    for g in range(model.ngeom):
        if model.geom_contype[g] or model.geom_conaffinity[g]:
            out[model.geom(g).name] = tuple(getattr(model, f)[g].tolist() for f in FIELDS)
    return out


def test_column_neither_collides_nor_weighs(scenes) -> None:
    with_column, without = scenes
    geom = with_column.model.geom("link1_column")
    assert (geom.contype[0], geom.conaffinity[0]) == (0, 0)
    assert _colliding(with_column.model) == _colliding(without.model)
    for field in ("body_mass", "body_inertia", "body_ipos", "body_iquat"):
        assert np.array_equal(getattr(with_column.model, field), getattr(without.model, field))


def test_simulation_is_bit_identical(scenes) -> None:
    with_column, without = scenes
    # The settled start already ran two seconds of contacts between plates and rack.
    assert np.array_equal(with_column.initial_state, without.initial_state)
    torques = np.random.default_rng(3).uniform(-1, 1, (300, 7)) * np.array(TORQUE_LIMITS) * 0.3
    for scene in scenes:
        scene.set_state(scene.initial_state)
    for tau in torques:
        for scene in scenes:
            scene.data.ctrl[:7] = tau
            mujoco.mj_step(scene.model, scene.data)
        assert with_column.data.ncon == without.data.ncon
    for name in ("qpos", "qvel", "qacc", "qfrc_constraint"):
        assert np.array_equal(getattr(with_column.data, name), getattr(without.data, name)), name


WIDTH, HEIGHT = 320, 240


def _geom_ids_seen(scene, camera: str) -> np.ndarray:
    """The geom drawn at every pixel (-1: none) with the arm at home."""
    mujoco.mj_resetDataKeyframe(scene.model, scene.data, 0)
    mujoco.mj_forward(scene.model, scene.data)
    with mujoco.Renderer(scene.model, height=HEIGHT, width=WIDTH) as renderer:
        renderer.enable_segmentation_rendering()
        renderer.update_scene(scene.data, camera)
        raw = renderer.render()
    ids = raw[..., 0].astype(int)
    ids[raw[..., 1] != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1
    return ids


def _pixel(scene, camera: str, point: np.ndarray) -> tuple[int, int]:
    """Row and column where a world point projects in ``camera`` (MuJoCo looks along -z)."""
    cam = scene.model.camera(camera).id
    rot = scene.data.cam_xmat[cam].reshape(3, 3)
    local = rot.T @ (point - scene.data.cam_xpos[cam])
    focal = HEIGHT / 2 / np.tan(np.deg2rad(scene.model.cam_fovy[cam]) / 2)
    return (
        int(HEIGHT / 2 - focal * local[1] / -local[2]),
        int(WIDTH / 2 + focal * local[0] / -local[2]),
    )


def test_column_is_drawn_where_the_arm_had_a_gap(scenes) -> None:
    with_column, without = scenes
    column = with_column.model.geom("link1_column").id
    seen, before = _geom_ids_seen(with_column, "overview"), _geom_ids_seen(without, "overview")
    links = [without.model.body(f"link{i}").id for i in range(1, 8)]
    base = with_column.data.xpos[with_column.model.body("link0").id]
    # Joint 1's axis between the base's top (0.14 m) and the shoulder housing (0.27 m).
    for height in np.linspace(0.16, 0.25, 6):
        row, col = _pixel(with_column, "overview", base + [0.0, 0.0, height])
        assert seen[row, col] == column, height
        # Without it the same pixel showed the base's top, the table or nothing.
        shown = before[row, col]
        assert shown < 0 or without.model.geom_bodyid[shown] not in links, height
