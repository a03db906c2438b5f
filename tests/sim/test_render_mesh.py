"""Render meshes: the cameras see the same surfaces as the primitives, and physics never
sees the meshes."""

import cv2
import mujoco
import numpy as np
import pytest

from pvp.sim.config import DishRackConfig, SceneConfig
from pvp.sim.render_mesh import COLLISION_GROUP, RENDER_GROUP
from pvp.sim.scene import build_scene
from pvp.sim.sensors import SceneCamera
from tests.awake import awake_data

SIDE_BY_SIDE = DishRackConfig(num_slots=6, plate_slots=(0, 2, 3, 5))


@pytest.fixture(scope="module", params=[DishRackConfig(), SIDE_BY_SIDE], ids=["default", "6"])
def scenes(request):
    """The same state built with render meshes and with the primitives drawn."""
    merged = build_scene(SceneConfig(rack=request.param))
    plain = build_scene(SceneConfig(rack=request.param, render_meshes=False))
    merged.set_state(plain.initial_state)
    return merged, plain


def _capture(scene):
    with SceneCamera(scene, np.random.default_rng(0)) as cam:
        return cam.ideal_depth(), cam.segmentation()


def _inside(seg: np.ndarray, index: int) -> np.ndarray:
    """An object's pixels a pixel away from its outline (where grazing rims jump in depth)."""
    return cv2.erode((seg == index).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)


def test_the_scene_camera_sees_the_primitives_surfaces(scenes):
    merged, plain = scenes
    depth_m, seg_m = _capture(merged)
    depth_p, seg_p = _capture(plain)
    assert (seg_p >= 0).sum() > 5000
    # The meshes tessellate the capsules as the renderer does: outlines move by a pixel.
    assert np.mean(seg_m == seg_p) > 0.995
    for index in range(len(merged.objects)):
        inside = _inside(seg_p, index) & _inside(seg_m, index)
        assert inside.sum() > 0.8 * (seg_p == index).sum()
        # Facets of the rim's crown lie differently by a millimetre at most.
        assert np.mean(np.abs(depth_m[inside] - depth_p[inside]) < 0.002) > 0.999


def test_drawn_geoms_have_no_contacts_and_no_mass(scenes):
    merged, _ = scenes
    m = merged.model
    bodies = [m.body("rack").id, *(m.body(name).id for name in merged.objects)]
    for body in bodies:
        geoms = np.flatnonzero(m.geom_bodyid == body)
        drawn = geoms[m.geom_group[geoms] == RENDER_GROUP]
        assert len(drawn) >= 1
        assert np.all(m.geom_type[drawn] == mujoco.mjtGeom.mjGEOM_MESH)
        assert np.all(m.geom_contype[drawn] == 0) and np.all(m.geom_conaffinity[drawn] == 0)
        colliding = geoms[m.geom_group[geoms] == COLLISION_GROUP]
        assert np.all(m.geom_contype[colliding] > 0)
    d = awake_data(merged)
    render_geoms = set(np.flatnonzero(m.geom_type == mujoco.mjtGeom.mjGEOM_MESH).tolist())
    for i in range(d.ncon):
        assert {int(d.contact.geom1[i]), int(d.contact.geom2[i])}.isdisjoint(render_geoms)


def test_the_meshes_change_no_mass_or_inertia(scenes):
    merged, plain = scenes
    for name in ("rack", *merged.objects):
        a, b = merged.model.body(name), plain.model.body(name)
        assert a.mass[0] == pytest.approx(b.mass[0])
        np.testing.assert_allclose(a.inertia, b.inertia)
