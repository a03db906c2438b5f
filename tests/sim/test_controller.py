"""Impedance control: tracking, holding under gravity, compliance under known forces."""

import mujoco
import numpy as np
import pytest

from pvp.se3 import angle_between, make_pose, rotvec_to_matrix
from pvp.sim import controller, impedance_law
from pvp.sim.config import DEFAULT_PLATES, DishRackConfig, SceneConfig
from pvp.sim.controller import MINIMAL, STIFF, Stiffness
from pvp.sim.robot import SimRobot
from pvp.sim.scene import build_scene

CONTACT_FORCE_BOUND = 5.0  # N: a compliant press stays below it, a stiff one does not


@pytest.fixture(scope="module")
def robot():
    return SimRobot(build_scene())


def test_settles_on_reachable_targets_within_2mm_and_1deg(robot):
    rng = np.random.default_rng(3)
    for _ in range(4):
        robot.reset()
        tcp = robot.scene.tcp_pose()
        target = make_pose(
            tcp[:3, 3] + rng.uniform([-0.1, -0.15, -0.15], [0.15, 0.15, 0.05]),
            rotvec_to_matrix(rng.normal(0, 0.25, 3)) @ tcp[:3, :3],
        )
        result = robot.move_to(target, settle=1.0)
        assert result.position_error < 0.002
        assert np.degrees(result.rotation_error) < 1.0


def test_holds_its_pose_under_gravity(robot):
    robot.reset()
    start = robot.scene.tcp_pose()
    robot.wait(2.0)
    end = robot.scene.tcp_pose()
    assert np.linalg.norm(end[:3, 3] - start[:3, 3]) < 1e-4
    assert angle_between(end[:3, :3], start[:3, :3]) < 1e-3


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_external_force_displaces_tcp_by_f_over_k(robot, axis):
    robot.reset()
    k = 200.0
    robot.set_stiffness(Stiffness.uniform(k, 30.0))
    robot.wait(0.5)
    before = robot.scene.tcp_pose()[:3, 3].copy()
    force = np.zeros(3)
    force[axis] = 6.0
    d, hand = robot.data, robot.model.body("hand").id
    # xfrc_applied acts at the body's centre of mass: add the moment that moves it to the TCP.
    d.xfrc_applied[hand, :3] = force
    d.xfrc_applied[hand, 3:] = np.cross(before - d.xipos[hand], force)
    robot.wait(3.0)
    d.xfrc_applied[:] = 0.0
    moved = robot.scene.tcp_pose()[:3, 3] - before
    robot.set_stiffness(STIFF)
    assert moved[axis] == pytest.approx(force[axis] / k, rel=0.2)


def _rack_contact_force(scene) -> float:
    m, d = scene.model, scene.data
    rack = m.body("rack").id
    robot_bodies = {m.body(n).id for n in ("hand", "left_finger", "right_finger", "link7")}
    total = 0.0
    wrench = np.zeros(6)
    for i in range(d.ncon):
        b1 = int(m.geom_bodyid[d.contact.geom1[i]])
        b2 = int(m.geom_bodyid[d.contact.geom2[i]])
        if {b1, b2} & robot_bodies and rack in (b1, b2):
            mujoco.mj_contactForce(m, d, i, wrench)
            total += abs(wrench[0])  # normal component
    return total


def _press_on_rail(stiffness: Stiffness) -> float:
    # One plate at the far end keeps the rail near slot 2 free for the fingers.
    rack = DishRackConfig(plates=DEFAULT_PLATES[:1], plate_slots=(7,))
    scene = build_scene(SceneConfig(rack=rack))
    robot = SimRobot(scene)
    robot.actuate_gripper(True)
    rail_top = scene.rack.rail_height + scene.rack.rail_radius
    x = scene.config.rack.center[0] + scene.rack.rail_offset
    y = scene.slots[2].center[1]
    tip_below_tcp = scene.hand.pad_length / 2
    above = make_pose([x, y, rail_top + tip_below_tcp + 0.02], robot.scene.tcp_pose()[:3, :3])
    robot.move_to(above)
    robot.set_stiffness(stiffness)
    pressed = above.copy()
    pressed[2, 3] -= 0.05  # 3 cm past the rail's top
    robot.move_to(pressed, speed=0.05, settle=1.0)
    return _rack_contact_force(scene)


def test_minimal_stiffness_keeps_contact_force_low_where_a_stiff_arm_pushes_hard():
    compliant = _press_on_rail(MINIMAL)
    stiff = _press_on_rail(STIFF)
    assert compliant < CONTACT_FORCE_BOUND
    assert stiff > CONTACT_FORCE_BOUND


def _textbook_torque(robot: SimRobot) -> np.ndarray:
    """The module docstring's law, written plainly: world-frame J, explicit null space."""
    c, m, d = robot.controller, robot.model, robot.data
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jacp, jacr, c.site_id)
    dofs = c.dof_adr
    jac = np.vstack([jacp[:, dofs], jacr[:, dofs]])
    r = d.site_xmat[c.site_id].reshape(3, 3)
    rot = np.kron(np.eye(2), r)  # TCP frame to world, both halves
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, d.site_xmat[c.site_id])
    rot_err = np.zeros(3)
    mujoco.mju_subQuat(rot_err, c._target_quat, quat)
    err = np.concatenate([r.T @ (c.target_pos - d.site_xpos[c.site_id]), rot_err])
    twist = rot.T @ jac @ d.qvel[dofs]
    k, damp = np.diag(c._gains[:, :6]), -np.diag(c._gains[:, 6:])
    wrench = rot @ (k * err - damp * twist)
    cfg = c.config
    pull = (
        cfg.nullspace_stiffness * (c.posture - d.qpos[dofs]) - cfg.nullspace_damping * d.qvel[dofs]
    )
    null = np.eye(7) - jac.T @ np.linalg.inv(jac @ jac.T + 1e-4 * np.eye(6)) @ jac
    tau = jac.T @ wrench + null @ pull + d.qfrc_bias[dofs]
    return np.clip(tau, -c._limits, c._limits)


def test_torques_follow_the_textbook_law_on_random_motions(robot):
    rng = np.random.default_rng(5)
    robot.reset()
    for _ in range(20):
        tcp = robot.scene.tcp_pose()
        robot.set_target(
            make_pose(
                tcp[:3, 3] + rng.uniform(-0.05, 0.05, 3),
                rotvec_to_matrix(rng.normal(0, 0.3, 3)) @ tcp[:3, :3],
            )
        )
        robot.set_stiffness(
            Stiffness(tuple(rng.uniform(20, 4000, 3)), tuple(rng.uniform(2, 250, 3)))
        )
        robot.controller.posture[:] = robot.data.qpos[:7] + rng.normal(0, 0.3, 7)
        for _ in range(25):
            expected = _textbook_torque(robot)
            got = robot.controller.compute(robot.data).copy()
            np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9)
            robot.step()
    robot.set_stiffness(STIFF)


def test_the_compiled_rotation_error_matches_mujocos_over_every_branch():
    # Rotations of every size, and about each axis near a half turn, take each branch of the
    # matrix-to-quaternion conversion and the wrap of angles past pi.
    rng = np.random.default_rng(9)
    rotvecs = [rng.normal(0, s, 3) for s in (0.01, 0.5, 2.0, 3.0) for _ in range(25)]
    rotvecs += [3.1 * np.eye(3)[i] for i in range(3)]
    target = np.zeros(4)
    for rotvec, target_rotvec in zip(rotvecs, rotvecs[::-1], strict=True):
        xmat = rotvec_to_matrix(rotvec).reshape(9)
        mujoco.mju_mat2Quat(target, rotvec_to_matrix(target_rotvec).reshape(9))
        current, expected = np.zeros(4), np.zeros(3)
        mujoco.mju_mat2Quat(current, xmat)
        mujoco.mju_subQuat(expected, target, current)
        got = np.zeros(6)
        impedance_law._pose_error(np.zeros(3), xmat, np.zeros(3), target, got)
        np.testing.assert_allclose(got[3:], expected, atol=1e-9)


def _raises_wrapped(cause: BaseException):
    def law(*args):
        raise SystemError(
            "CPUDispatcher(arm_torques) returned a result with an exception set"
        ) from cause

    return law


def test_a_ctrl_c_wrapped_by_the_compiled_call_reaches_the_caller_as_itself(robot, monkeypatch):
    # The compiled law hands back a Ctrl-C that lands inside its call as a SystemError whose
    # cause is the KeyboardInterrupt; every command's Ctrl-C handling waits for the latter.
    monkeypatch.setattr(controller, "arm_torques", _raises_wrapped(KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        robot.controller.compute(robot.data)


def test_other_errors_of_the_compiled_call_are_not_taken_for_a_ctrl_c(robot, monkeypatch):
    monkeypatch.setattr(controller, "arm_torques", _raises_wrapped(ValueError("bad shape")))
    with pytest.raises(SystemError):
        robot.controller.compute(robot.data)
