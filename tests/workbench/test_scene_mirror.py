"""SceneMirror: one node per visible geom, one pose per body."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from pvp.sim.visual import geom_rgba, geom_trimesh
from tests.workbench.conftest import TOY_VISIBLE
from workbench.scene_mirror import SceneMirror


def _geom_id(model: mujoco.MjModel, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)


def test_one_node_per_visible_geom(server, toy_model) -> None:
    mirror = SceneMirror(server, toy_model)
    expected = {_geom_id(toy_model, n) for n in TOY_VISIBLE}
    assert set(mirror.geom_nodes) == expected
    # Frames only for bodies with drawn geoms: world, box_body, round_body, mesh_body.
    assert set(mirror.body_frames) == {int(toy_model.geom_bodyid[g]) for g in expected}
    empty = mujoco.mj_name2id(toy_model, mujoco.mjtObj.mjOBJ_BODY, "empty_body")
    assert empty not in mirror.body_frames
    # Every geom node hangs under its body's frame.
    for geom_id, node in mirror.geom_nodes.items():
        frame = mirror.body_frames[int(toy_model.geom_bodyid[geom_id])]
        assert node.name.startswith(frame.name + "/")
        np.testing.assert_allclose(node.position, toy_model.geom_pos[geom_id])


def test_starts_at_rest_pose(server, toy_model) -> None:
    mirror = SceneMirror(server, toy_model)
    box = mujoco.mj_name2id(toy_model, mujoco.mjtObj.mjOBJ_BODY, "box_body")
    mesh = mujoco.mj_name2id(toy_model, mujoco.mjtObj.mjOBJ_BODY, "mesh_body")
    np.testing.assert_allclose(mirror.body_frames[box].position, (0.0, 0.0, 0.5), atol=1e-9)
    np.testing.assert_allclose(mirror.body_frames[mesh].position, (0.5, 0.0, 0.8), atol=1e-9)


def test_group_filter_is_a_parameter(server, toy_model) -> None:
    mirror = SceneMirror(server, toy_model, root="/collision", groups=(3,))
    assert set(mirror.geom_nodes) == {_geom_id(toy_model, "box_collision")}


def test_update_moves_body_frames(server, toy_model) -> None:
    mirror = SceneMirror(server, toy_model)
    data = mujoco.MjData(toy_model)
    data.qpos[:3] = (0.3, -0.2, 0.7)  # free joint of box_body
    data.qpos[3:7] = (np.cos(0.3), 0.0, 0.0, np.sin(0.3))
    data.qpos[7] = 0.8  # hinge
    data.qpos[8] = 0.25  # slide
    mujoco.mj_kinematics(toy_model, data)
    xpos, xquat = data.xpos.copy(), data.xquat.copy()

    mirror.update(xpos, xquat)

    for body_id, frame in mirror.body_frames.items():
        np.testing.assert_allclose(frame.position, xpos[body_id], atol=1e-6)
        np.testing.assert_allclose(frame.wxyz, xquat[body_id], atol=1e-6)
    box = mujoco.mj_name2id(toy_model, mujoco.mjtObj.mjOBJ_BODY, "box_body")
    np.testing.assert_allclose(mirror.body_frames[box].position, (0.3, -0.2, 0.7), atol=1e-6)


def test_update_rejects_wrong_shapes(server, toy_model) -> None:
    mirror = SceneMirror(server, toy_model)
    with pytest.raises(ValueError, match="nbody|expected"):
        mirror.update(np.zeros((2, 3)), np.zeros((2, 4)))


def test_geom_meshes_have_mujoco_sizes(toy_model) -> None:
    def extents(name: str) -> np.ndarray:
        mesh = geom_trimesh(toy_model, _geom_id(toy_model, name))
        assert isinstance(mesh, trimesh.Trimesh)
        return mesh.extents

    np.testing.assert_allclose(extents("box"), (0.2, 0.1, 0.04), atol=1e-9)
    np.testing.assert_allclose(extents("capsule"), (0.04, 0.04, 0.24), atol=1e-3)
    np.testing.assert_allclose(extents("cylinder"), (0.06, 0.06, 0.1), atol=1e-3)
    np.testing.assert_allclose(extents("egg"), (0.06, 0.04, 0.02), atol=2e-3)
    np.testing.assert_allclose(extents("floor")[:2], (4.0, 4.0))
    tetra = geom_trimesh(toy_model, _geom_id(toy_model, "tetra"))
    assert tetra is not None and len(tetra.faces) == 4


def test_material_colour_used_when_geom_rgba_is_default(toy_model) -> None:
    np.testing.assert_allclose(geom_rgba(toy_model, _geom_id(toy_model, "floor")), (1, 0, 0, 1))
    np.testing.assert_allclose(geom_rgba(toy_model, _geom_id(toy_model, "box")), (0, 1, 0, 1))
