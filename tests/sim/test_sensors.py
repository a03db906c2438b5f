"""Sensors: wrist camera sees a held plate, segmentation maps to names, tactile sees depth."""

import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from pvp.se3 import angle_between
from pvp.sim.config import CameraConfig, SceneConfig
from pvp.sim.controller import ROTATION_COMPLIANT
from pvp.sim.reference_grasps import close_on, hold_reference_grasp, plate_rim_grasp
from pvp.sim.robot import PoseLogger, SimRobot
from pvp.sim.scene import build_scene
from pvp.sim.sensors import SceneCamera, TactileSensor, WristCamera

ACTIVE = 1e-4  # m: a taxel counts as touching above 0.1 mm


@pytest.fixture(scope="module")
def holding():
    scene = build_scene()
    robot = SimRobot(scene)
    hold_reference_grasp(robot, "blue_plate")
    return robot


def test_wrist_image_shows_the_held_plate(holding):
    scene = holding.scene
    with WristCamera(scene) as cam:
        rgb = cam.rgb()
        seg = cam.segmentation()
    assert rgb.shape == (128, 128, 3) and rgb.dtype == np.uint8
    blue = list(scene.objects).index("blue_plate")
    share = float((seg == blue).mean())
    assert share > 0.15, f"held plate covers only {share:.0%} of the wrist image"
    # The plate's pixels have the plate's colour (blue dominant), not the table's.
    mean = rgb[seg == blue].mean(axis=0)
    assert mean[2] > mean[0] and mean[2] > mean[1]


def test_contact_test_sees_which_plate_the_fingers_hold(holding):
    from pvp.sim.placement import touches_fingers

    assert touches_fingers(holding.scene, "blue_plate")
    assert not touches_fingers(holding.scene, "green_plate")


def test_scene_segmentation_ids_map_back_to_object_names():
    scene = build_scene()
    with SceneCamera(scene, np.random.default_rng(0)) as cam:
        frame = cam.capture()
    assert frame.object_names == tuple(scene.objects)
    ids = set(np.unique(frame.segmentation).tolist()) - {-1}
    assert {frame.object_names[i] for i in ids} == set(scene.objects)
    for i in ids:  # each mask is coloured like its object
        mean = frame.rgb[frame.segmentation == i].mean(axis=0) / 255
        rgba = np.array(scene.objects[frame.object_names[i]].rgba[:3])
        assert np.argmax(mean) == np.argmax(rgba)


def test_pixel_noise_depth_and_calibration_error_follow_the_config():
    noisy = SceneConfig(
        camera=CameraConfig(
            depth_model="pixel-noise", depth_noise=0.004, extrinsic_translation_error=0.01
        )
    )
    clean = SceneConfig(
        camera=CameraConfig(
            depth_model="ideal", extrinsic_translation_error=0.0, extrinsic_rotation_error_deg=0.0
        )
    )
    s_noisy, s_clean = build_scene(noisy), build_scene(clean)
    with (
        SceneCamera(s_noisy, np.random.default_rng(1)) as a,
        SceneCamera(s_clean, np.random.default_rng(1)) as b,
    ):
        fa, fb = a.capture(), b.capture()
        offsets = [
            np.linalg.norm(SceneCamera(s_noisy, np.random.default_rng(k)).calibration_error[:3, 3])
            for k in range(20)
        ]
    table = (fb.segmentation == -1) & (fb.depth < 3.0)
    noise = (fa.depth - fb.depth)[table]
    assert np.std(noise) == pytest.approx(0.004, rel=0.1)
    np.testing.assert_allclose(fb.cam_to_world, b.pose(), atol=1e-12)
    # |N(0, s^2 I3)| has mean s * sqrt(8/pi) = 1.596 s
    assert np.mean(offsets) == pytest.approx(0.01 * 1.596, rel=0.35)


def _grip(depth: float):
    scene = build_scene()
    robot = SimRobot(scene)
    close_on(robot, plate_rim_grasp(scene, "green_plate", depth=depth))
    reading = TactileSensor(scene).read()
    return robot, reading


def test_tactile_contact_area_grows_with_grasp_depth():
    _, shallow = _grip(0.006)
    _, deep = _grip(0.018)
    for side in ("left", "right"):
        n_shallow = int((getattr(shallow, side) > ACTIVE).sum())
        n_deep = int((getattr(deep, side) > ACTIVE).sum())
        assert n_deep > n_shallow + 15, (side, n_shallow, n_deep)
        # a deep grasp's patch reaches further from the fingertip (row 0)
        rows_deep = np.nonzero((getattr(deep, side) > ACTIVE).any(axis=1))[0]
        assert rows_deep.max() >= 6


def test_steps_skip_the_taxels_and_a_read_gives_what_the_step_would_have_written():
    flag = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    runs = []
    for sensors_in_step in (False, True):
        scene = build_scene()
        if sensors_in_step:
            scene.model.opt.disableflags &= ~flag
        robot = SimRobot(scene)
        close_on(robot, plate_rim_grasp(scene, "green_plate", depth=0.012))
        scene.data.sensordata[:] = -1.0
        robot.step(5)
        stepped = scene.data.sensordata.copy()
        reading = TactileSensor(scene).read()
        runs.append((stepped, scene.data.sensordata.copy(), reading, scene.get_state()))
    (skipped, read, reading, state), (written, _, reading_on, state_on) = runs
    assert np.all(skipped == -1.0), "a step computed the sensors"
    np.testing.assert_array_equal(state, state_on)  # sensors feed nothing back
    np.testing.assert_array_equal(read, written)
    for side in ("left", "right"):
        assert (getattr(reading, side) > ACTIVE).sum() > 10
        np.testing.assert_array_equal(getattr(reading, side), getattr(reading_on, side))


def test_pose_logger_samples_at_120_hz_with_timestamps():
    scene = build_scene()
    robot = SimRobot(scene)
    logger = PoseLogger(robot, 120.0)
    logger.start()
    target = scene.tcp_pose()
    target[2, 3] += 0.05
    robot.move_to(target, settle=0.6)
    times, poses = logger.stop()
    gaps = np.diff(times)
    assert gaps.mean() == pytest.approx(1 / 120, rel=0.02)
    assert gaps.max() < 1 / 120 + robot.dt + 1e-9
    assert poses.shape == (len(times), 4, 4)
    assert poses[-1][2, 3] - poses[0][2, 3] == pytest.approx(0.05, abs=0.002)
    assert angle_between(poses[0][:3, :3], poses[-1][:3, :3]) < 0.01


def test_retrieval_compliance_keeps_the_plate_in_hand(holding):
    # Rotation-compliant and stiff in translation: the held plate rises with the hand.
    scene = holding.scene
    holding.set_stiffness(ROTATION_COMPLIANT)
    before = scene.object_pose("blue_plate")[2, 3]
    target = scene.tcp_pose()
    target[2, 3] += 0.05
    holding.move_to(target)
    assert scene.object_pose("blue_plate")[2, 3] - before == pytest.approx(0.05, abs=0.01)


def test_importing_pvp_renders_on_the_calling_thread_unless_told_otherwise():
    probe = "import os, pvp; print(os.environ['LP_NUM_THREADS'])"
    env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
    run = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True)
    assert run.stdout.strip() == "0", run.stderr
    env["LP_NUM_THREADS"] = "2"  # a user's own setting stands
    run = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True)
    assert run.stdout.strip() == "2", run.stderr
