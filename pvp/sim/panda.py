"""The Franka Emika Panda and the Franka hand, built in code with MjSpec.

Kinematics follow Franka's published modified (Craig) Denavit-Hartenberg table; link masses,
centres of mass and inertias are the identified values of Gaz et al. (2019), as also used by
MuJoCo Menagerie. Geometry is primitives: a capsule along each link, boxes for the hand. Arm
geoms use ``contype=1, conaffinity=0`` so that links never collide with each other but do
collide with scene objects (which have ``conaffinity=1``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

# Modified DH, one row per joint i = 1..7: (a_{i-1}, d_i, alpha_{i-1}); then the flange.
DH_TABLE: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -np.pi / 2),
    (0.0, 0.316, np.pi / 2),
    (0.0825, 0.0, np.pi / 2),
    (-0.0825, 0.384, -np.pi / 2),
    (0.0, 0.0, np.pi / 2),
    (0.088, 0.0, np.pi / 2),
)
FLANGE_DH: tuple[float, float, float] = (0.0, 0.107, 0.0)
BASE_TOP = 0.14  # metres: the top of link0's cylinder above the base frame
LINK1_RADIUS = 0.06  # link 1's drawn column, as wide as the shoulder's joint housing
HAND_YAW = -np.pi / 4  # the hand is mounted rotated -45 degrees about the flange z axis
TCP_OFFSET = 0.1034  # metres from the flange along its z axis to the point between the pads

JOINT_LIMITS: tuple[tuple[float, float], ...] = (
    (-2.8973, 2.8973),
    (-1.7628, 1.7628),
    (-2.8973, 2.8973),
    (-3.0718, -0.0698),
    (-2.8973, 2.8973),
    (-0.0175, 3.7525),
    (-2.8973, 2.8973),
)
TORQUE_LIMITS: tuple[float, ...] = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
HOME_Q: tuple[float, ...] = (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4)

# (mass kg, centre of mass (3,), full inertia (ixx, iyy, izz, ixy, ixz, iyz)) in DH frames.
LINK_INERTIALS: tuple[tuple[float, tuple[float, ...], tuple[float, ...]], ...] = (
    (
        4.970684,
        (0.003875, 0.002081, -0.04762),
        (0.70337, 0.70661, 0.009117, -0.000139, 0.006772, 0.019169),
    ),
    (
        0.646926,
        (-0.003141, -0.02872, 0.003495),
        (0.007962, 0.02811, 0.025995, -0.003925, 0.010254, 0.000704),
    ),
    (
        3.228604,
        (0.027518, 0.039252, -0.066502),
        (0.037242, 0.036155, 0.01083, -0.004761, -0.011396, -0.012805),
    ),
    (
        3.587895,
        (-0.05317, 0.104419, 0.027454),
        (0.025853, 0.019552, 0.028323, 0.007796, -0.001332, 0.008641),
    ),
    (
        1.225946,
        (-0.011953, 0.041065, -0.038437),
        (0.035549, 0.029474, 0.008627, -0.002117, -0.004037, 0.000229),
    ),
    (
        1.666555,
        (0.060149, -0.014117, -0.010517),
        (0.001964, 0.004354, 0.005433, 0.000109, -0.001158, 0.000341),
    ),
    (
        0.735522,
        (0.010517, -0.004252, 0.061597),
        (0.012516, 0.010027, 0.004815, -0.000428, -0.001196, -0.000741),
    ),
)
HAND_MASS = 0.73
FINGER_MASS = 0.015
FINGER_BASE_Z = 0.0584  # where each finger's body sits on the hand, along the approach axis
FINGER_TRAVEL = 0.04  # metres per finger; the hand opens 0.08 m
FINGER_OPEN_TARGET = FINGER_TRAVEL  # gripper drive set point (m per finger): fully open
FINGER_CLOSED_TARGET = -0.01  # set point past closed, so the force saturates on an object
# The drive's rotor inertia, reflected onto the slide through the spindle, outweighs the 15 g
# finger; it also keeps the 20 N drive from throwing a finger into the object in a step where
# the pad's contact goes slack (tests/sim/test_gripper.py).
FINGER_ARMATURE = 0.15

# The hand's housing: a capsule across the fingers in the hand frame (x, y, z), and each
# finger's body behind its fingertip (half sizes x, y, z), recessed from the pad's face.
PALM_RADIUS = 0.025
PALM_HALF_LENGTH = 0.075
PALM_Z = 0.034
FINGER_BODY_HALF = (0.011, 0.006, 0.018)
FINGER_BODY_RECESS = 0.003


@dataclass(frozen=True)
class HandBox:
    """A box around a part of the hand behind the finger pads, in the TCP frame.

    x runs along the pads' width, y along the closing axis, z along the approach. The box
    is mirrored about the TCP's x-z plane (both fingers, both ends of the housing).

    Attributes:
        half_x: Half its extent along x, metres.
        y: (inner, outer) distance from the closing axis's centre, metres; for a part that
            moves with a finger, from that finger's pad face.
        z: (near, far) along the approach, relative to the TCP, metres (negative: behind it).
        on_finger: Whether it moves with the finger as the hand opens.
    """

    half_x: float
    y: tuple[float, float]
    z: tuple[float, float]
    on_finger: bool


def hand_boxes() -> tuple[HandBox, ...]:
    """The finger bodies and the housing, as boxes in the TCP frame (the grasp planner checks
    them for collisions; the fingertips are its pads)."""
    fx, fy, fz = FINGER_BODY_HALF
    finger_z = FINGER_BASE_Z - TCP_OFFSET  # the finger body starts here and runs 2 fz forward
    palm_z = PALM_Z - TCP_OFFSET
    return (
        HandBox(
            fx,
            (FINGER_BODY_RECESS, FINGER_BODY_RECESS + 2 * fy),
            (finger_z, finger_z + 2 * fz),
            True,
        ),
        HandBox(
            PALM_RADIUS,
            (0.0, PALM_HALF_LENGTH + PALM_RADIUS),
            (palm_z - PALM_RADIUS, palm_z + PALM_RADIUS),
            False,
        ),
    )


ARM_RGBA = (0.92, 0.92, 0.95, 1.0)
DARK_RGBA = (0.2, 0.2, 0.22, 1.0)
PAD_RGBA = (0.35, 0.35, 0.38, 1.0)


@dataclass(frozen=True)
class HandGeometry:
    """Dimensions of the finger pads, which the tactile sensor and grasp planner share.

    Attributes:
        pad_length: Extent along the approach axis (TCP z), metres.
        pad_width: Extent along TCP x, metres.
        pad_thickness: Half-thickness of the (non-colliding) sensing pad, metres.
        taxel_offset: How far the taxel plane sits in front of the fingertip's face, metres:
            the depth of the soft membrane a vision-based tactile sensor reads. The rigid tip
            barely sinks into an object (stiff finger contacts), so surfaces within this
            distance of the face count as touching, as the deformed membrane would.
        taxel_rows: Taxels along the pad length (row 0 at the fingertip).
        taxel_cols: Taxels along the pad width.
        finger_force: Saturation force of each finger, newtons.
    """

    pad_length: float = 0.020
    pad_width: float = 0.018
    pad_thickness: float = 0.0005
    taxel_offset: float = 0.001
    taxel_rows: int = 10
    taxel_cols: int = 9
    finger_force: float = 20.0

    @property
    def taxel_pitch(self) -> float:
        """Distance between neighbouring taxels, metres."""
        return self.pad_length / self.taxel_rows


def dh_transform(a: float, d: float, alpha: float, theta: float) -> np.ndarray:
    """Modified-DH link transform Rx(alpha) Tx(a) Rz(theta) Tz(d) as a 4x4 matrix."""
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array(
        [
            [ct, -st, 0.0, a],
            [st * ca, ct * ca, -sa, -d * sa],
            [st * sa, ct * sa, ca, d * ca],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def _quat_rx(alpha: float) -> list[float]:
    return [float(np.cos(alpha / 2)), float(np.sin(alpha / 2)), 0.0, 0.0]


def _quat_rz(theta: float) -> list[float]:
    return [float(np.cos(theta / 2)), 0.0, 0.0, float(np.sin(theta / 2))]


def _arm_geom(body: mujoco.MjsBody, **kwargs) -> mujoco.MjsGeom:
    geom = body.add_geom(**kwargs)
    geom.contype = 1
    geom.conaffinity = 0
    geom.group = 1
    return geom


# Finger contacts use their own solver parameters (priority over the object's), a 5 ms time
# constant and an impedance rising to 0.99 within 1 mm, so that the light fingers pressed by
# 20 N neither sink into a plate nor slip through it while the hand carries it.
FINGER_CONTACT_SOLREF = (0.005, 1.0)
FINGER_CONTACT_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)


def _stiff_finger_contact(geom: mujoco.MjsGeom) -> None:
    geom.priority = 1
    geom.solref = list(FINGER_CONTACT_SOLREF)
    geom.solimp = list(FINGER_CONTACT_SOLIMP)


def add_panda(
    spec: mujoco.MjSpec,
    base_pos: tuple[float, float, float] = (0.0, 0.0, 0.0),
    hand: HandGeometry | None = None,
) -> mujoco.MjsBody:
    """Add the Panda arm, hand, TCP site, finger pads and actuators to ``spec``.

    Names created: joints ``joint1..7``, ``finger_left``/``finger_right``; actuators
    ``torque1..7`` (motors, ctrl = torque) and ``gripper`` (ctrl = target finger opening per
    finger, metres); sites ``tcp`` and ``flange``; pad geoms ``pad_left``/``pad_right``;
    bodies ``link0..7``, ``hand``, ``left_finger``, ``right_finger``.

    Returns:
        The hand body, to which cameras can be attached.
    """
    hand = hand or HandGeometry()
    _add_links(spec, base_pos)
    _add_link_geoms(spec)
    _add_link1_column(spec)
    link7 = spec.body("link7")
    link7.add_site(name="flange", pos=[0, 0, FLANGE_DH[1]])
    body = _add_hand_body(link7)
    spec.add_mesh(name="taxels", uservert=_taxel_vertices(hand))
    for side, sign in (("left", 1.0), ("right", -1.0)):
        finger = _add_finger(body, hand, side, sign)
        _add_sensing_pad(spec, finger, hand, side, sign)
    _couple_fingers(spec)
    _add_arm_motors(spec)
    _add_gripper_drive(spec, hand)
    return body


def arm_model(base_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> mujoco.MjModel:
    """Compile the Panda alone (arm, hand, ``tcp`` site), its base at ``base_pos``: the model
    inverse kinematics solves on, free of the scene's objects and their free joints."""
    spec = mujoco.MjSpec()
    spec.modelname = "panda_ik"
    spec.compiler.degree = False
    add_panda(spec, base_pos=base_pos)
    return spec.compile()


def _add_links(spec: mujoco.MjSpec, base_pos: tuple[float, float, float]) -> None:
    """The base and the seven links from the DH table, with inertials and joints."""
    base = spec.worldbody.add_body(name="link0", pos=list(base_pos))
    _arm_geom(
        base,
        name="link0_geom",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.07, BASE_TOP / 2, 0],
        pos=[0, 0, BASE_TOP / 2],
        rgba=list(ARM_RGBA),
    )
    parent = base
    for i, (a, d, alpha) in enumerate(DH_TABLE):
        mass, com, inertia = LINK_INERTIALS[i]
        body = parent.add_body(name=f"link{i + 1}", pos=[a, -d * np.sin(alpha), d * np.cos(alpha)])
        body.quat = _quat_rx(alpha)
        body.mass = mass
        body.ipos = list(com)
        body.fullinertia = list(inertia)
        body.explicitinertial = True
        lo, hi = JOINT_LIMITS[i]
        body.add_joint(
            name=f"joint{i + 1}",
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 0, 1],
            range=[lo, hi],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            armature=0.1,
            damping=1.0,
        )
        parent = body


def _add_link_geoms(spec: mujoco.MjSpec) -> None:
    """Each link's capsule to the next joint's origin and a short one along its own axis.

    A compact, collision-ready silhouette, in each link's own frame.
    """
    chain = [*DH_TABLE[1:], FLANGE_DH]
    for i, (a, d, alpha) in enumerate(chain):
        body = spec.body(f"link{i + 1}")
        nxt = np.array([a, -d * np.sin(alpha), d * np.cos(alpha)])
        radius = 0.06 if i < 4 else 0.045
        if np.linalg.norm(nxt) > 1e-6:
            _arm_geom(
                body,
                name=f"link{i + 1}_geom",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                size=[radius, 0, 0],
                fromto=[0, 0, 0, *nxt.tolist()],
                rgba=list(ARM_RGBA),
            )
        _arm_geom(
            body,
            name=f"link{i + 1}_joint_geom",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[radius * 1.02, radius * 0.9, 0],
            rgba=list(DARK_RGBA if i % 2 else ARM_RGBA),
        )


def _add_link1_column(spec: mujoco.MjSpec) -> None:
    """Link 1's column from the base's top up to the shoulder, drawn but never touched.

    Joint 2 sits on joint 1's axis (a = d = 0 in its DH row), so the chain gives link 1 no
    length to draw; without the column the arm floats 19 cm above its base. It has no
    contacts and no mass (the links' inertials are explicit), so the physics is unchanged.
    """
    shoulder_height = DH_TABLE[0][1]
    bottom = BASE_TOP - shoulder_height + LINK1_RADIUS  # the cap's lowest point on the base
    geom = spec.body("link1").add_geom(
        name="link1_column",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[LINK1_RADIUS, 0, 0],
        fromto=[0, 0, bottom, 0, 0, 0],
        rgba=list(ARM_RGBA),
    )
    geom.contype = 0
    geom.conaffinity = 0
    geom.group = 1


def _add_hand_body(link7: mujoco.MjsBody) -> mujoco.MjsBody:
    """The hand on the flange: its inertial, housing, mount and the TCP site."""
    body = link7.add_body(name="hand", pos=[0, 0, FLANGE_DH[1]], quat=_quat_rz(HAND_YAW))
    body.mass = HAND_MASS
    body.ipos = [-0.01, 0.0, 0.03]
    body.inertia = [0.001, 0.0025, 0.0017]
    body.explicitinertial = True
    # The hand's housing: 20 cm across the fingers, rounded at the ends like the real one
    # (a box's square ends catch on neighbouring plates in the rack).
    _arm_geom(
        body,
        name="hand_palm",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[PALM_RADIUS, 0, 0],
        fromto=[0, -PALM_HALF_LENGTH, PALM_Z, 0, PALM_HALF_LENGTH, PALM_Z],
        rgba=list(ARM_RGBA),
    )
    _arm_geom(
        body,
        name="hand_mount",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.04, 0.008, 0],
        pos=[0, 0, 0.008],
        rgba=list(DARK_RGBA),
    )
    body.add_site(name="tcp", pos=[0, 0, TCP_OFFSET], size=[0.004, 0, 0], rgba=[1, 0, 0, 0.6])
    return body


def _taxel_vertices(hand: HandGeometry) -> list[float]:
    """Taxel positions shared by both pads, flattened: a grid in the pad geom's y-z plane.

    A small alternating relief in x keeps MuJoCo from rejecting a perfectly coplanar convex
    hull. The grid is elongated in z and thin in x so that the mesh's principal frame (which
    the compiler moves vertices into) is the identity: the taxels then stay where they are put.
    """
    pitch = hand.taxel_pitch
    verts = []
    for r in range(hand.taxel_rows):
        for c in range(hand.taxel_cols):
            relief = 0.00005 if (r + c) % 2 else -0.00005
            z = (r - (hand.taxel_rows - 1) / 2) * pitch
            y = (c - (hand.taxel_cols - 1) / 2) * (hand.pad_width / hand.taxel_cols)
            verts += [relief, y, z]
    return verts


def _add_finger(
    hand_body: mujoco.MjsBody, hand: HandGeometry, side: str, sign: float
) -> mujoco.MjsBody:
    """One finger: its slide joint, a recessed body geom and the fingertip that carries the
    contact."""
    finger = hand_body.add_body(name=f"{side}_finger", pos=[0, 0, FINGER_BASE_Z])
    finger.mass = FINGER_MASS
    finger.inertia = [2.4e-6, 2.4e-6, 1.0e-6]
    finger.ipos = [0, sign * 0.01, 0.03]
    finger.explicitinertial = True
    slide = finger.add_joint(
        name=f"finger_{side}",
        type=mujoco.mjtJoint.mjJNT_SLIDE,
        axis=[0, sign, 0],
        range=[0.0, FINGER_TRAVEL],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        damping=5.0,
        armature=FINGER_ARMATURE,
    )
    slide.solref_limit = [0.004, 1.0]  # the default limit lets 40 N push 7 mm past it
    body_geom = _arm_geom(
        finger,
        name=f"{side}_finger_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(FINGER_BODY_HALF),
        # recessed: only the pads touch the object
        pos=[0, sign * (FINGER_BODY_RECESS + FINGER_BODY_HALF[1]), FINGER_BODY_HALF[2]],
        rgba=list(DARK_RGBA),
    )
    _stiff_finger_contact(body_geom)
    # The fingertip carries the contact: a box whose inner face is the finger's origin
    # plane, high friction and a stiff contact so the grip neither creeps nor sinks in.
    tip = _arm_geom(
        finger,
        name=f"{side}_tip_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hand.pad_width / 2 + 0.001, 0.004, hand.pad_length / 2],
        pos=[0, sign * 0.004, TCP_OFFSET - FINGER_BASE_Z],
        rgba=list(PAD_RGBA),
    )
    tip.friction = [1.5, 0.01, 0.001]
    tip.condim = 4
    _stiff_finger_contact(tip)
    return finger


def _add_sensing_pad(
    spec: mujoco.MjSpec, finger: mujoco.MjsBody, hand: HandGeometry, side: str, sign: float
) -> None:
    """A finger's tactile sensor: a thin, non-colliding box and the taxel mesh read on it.

    The box's mid-plane (where the taxels sit) is ``taxel_offset`` in front of the tip's face,
    so a taxel reads once the object's surface comes within the membrane's depth, and the
    reading grows as it nears. Its local x is the pad normal (the taxel grid lies in the
    mesh's y-z plane): rotated 90 degrees about z. The pad is centred on the TCP along the
    approach axis.
    """
    pad = finger.add_geom(
        name=f"pad_{side}",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hand.pad_thickness, hand.pad_width / 2, hand.pad_length / 2],
        pos=[0, -sign * hand.taxel_offset, TCP_OFFSET - FINGER_BASE_Z],
        quat=_quat_rz(np.pi / 2),
        rgba=[0.1, 0.8, 0.9, 0.0],
    )
    pad.contype = 0
    pad.conaffinity = 0
    pad.group = 3
    spec.add_sensor(
        name=f"tactile_{side}",
        type=mujoco.mjtSensor.mjSENS_TACTILE,
        objtype=mujoco.mjtObj.mjOBJ_MESH,
        objname="taxels",
        reftype=mujoco.mjtObj.mjOBJ_GEOM,
        refname=f"pad_{side}",
    )


def _couple_fingers(spec: mujoco.MjSpec) -> None:
    """Couple the fingers as the real hand's rack-and-pinion does.

    A stiff equality ties them together, and the drive acts on a tendon that splits its force
    equally between both (a drive on one finger alone lets it run ahead and push the object
    out of the grasp).
    """
    spec.add_equality(
        type=mujoco.mjtEq.mjEQ_JOINT,
        name1="finger_right",
        name2="finger_left",
        data=[0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
        solref=[0.004, 1.0],
        solimp=[0.99, 0.999, 0.001, 0.5, 2.0],
    )
    split = spec.add_tendon(name="finger_split")
    split.wrap_joint("finger_left", 0.5)
    split.wrap_joint("finger_right", 0.5)
    spec.add_exclude(bodyname1="left_finger", bodyname2="right_finger")


def _add_arm_motors(spec: mujoco.MjSpec) -> None:
    """A torque motor on each arm joint, limited to Franka's published torques."""
    for i, limit in enumerate(TORQUE_LIMITS):
        spec.add_actuator(
            name=f"torque{i + 1}",
            target=f"joint{i + 1}",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            ctrlrange=[-limit, limit],
            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            forcerange=[-limit, limit],
            forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )


def _add_gripper_drive(spec: mujoco.MjSpec, hand: HandGeometry) -> None:
    """A stiff position drive on the finger tendon (the mean finger position).

    It saturates so that each finger presses with at most ``finger_force``; SimRobot slews
    its set point.
    """
    kp, kv = 8000.0, 300.0
    total_force = 2.0 * hand.finger_force  # the tendon halves it onto each finger
    spec.add_actuator(
        name="gripper",
        target="finger_split",
        trntype=mujoco.mjtTrn.mjTRN_TENDON,
        gaintype=mujoco.mjtGain.mjGAIN_FIXED,
        gainprm=[kp] + [0] * 9,
        biastype=mujoco.mjtBias.mjBIAS_AFFINE,
        biasprm=[0, -kp, -kv] + [0] * 7,
        ctrlrange=[FINGER_CLOSED_TARGET, FINGER_OPEN_TARGET],
        ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
        forcerange=[-total_force, total_force],
        forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE,
    )


def forward_kinematics_dh(q: np.ndarray) -> np.ndarray:
    """TCP pose in the base frame from the DH table alone (no MuJoCo), for checks."""
    t = np.eye(4)
    for (a, d, alpha), qi in zip(DH_TABLE, q, strict=True):
        t = t @ dh_transform(a, d, alpha, qi)
    t = t @ dh_transform(*FLANGE_DH, HAND_YAW)
    tcp = np.eye(4)
    tcp[2, 3] = TCP_OFFSET
    return t @ tcp
