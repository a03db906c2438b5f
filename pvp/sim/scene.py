"""Building a scene from its config: robot, fixtures, objects, cameras, solver settings."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import mujoco
import numpy as np

from pvp.errors import PhysicsFailure, UnknownObjectError
from pvp.outcomes import FailureMode
from pvp.se3 import matrix_to_quat, pose_from_pos_quat
from pvp.sim.config import RACK_TINE_RADIUS, PlateSpec, SceneConfig
from pvp.sim.labels import SceneObject
from pvp.sim.panda import (
    FINGER_OPEN_TARGET,
    FINGER_TRAVEL,
    HOME_Q,
    HandGeometry,
    add_panda,
)
from pvp.sim.render_mesh import merge_for_rendering
from pvp.sim.tableware import (
    RackGeometry,
    StandGeometry,
    add_dish_rack,
    add_plate,
    add_plate_stand,
    add_table,
    add_table_setting,
    plate_rest_height,
    stand_rest_height,
)
from pvp.tasks import Task, task_named

# Two plates lying on each other touch at 500 or more primitive pairs, and noslip's dense
# matrix grows with the square of the constraints: MuJoCo's default arena for this model
# (15 MB) drops every constraint there, or overflows. The arena is touched only as used.
ARENA_BYTES = 128 * 2**20

SETTLE_SECONDS = 1.5  # objects are dropped into place and settle before the scene is used
PLATE_LEAN_DEG = 9.0  # initial lean at most; the physics decides the final one
START_TINE_GAP = 0.001  # m a plate starts clear of the tine it leans towards
STAND_LEAN_SHORT_DEG = 1.5  # a plate starts this much short of the stand's lean and falls onto it
PLATE_DROP = 0.004  # m above its resting height a plate starts, so that it settles into place


@dataclass(frozen=True)
class Slot:
    """A rack slot, a valid placing target for a plate.

    Attributes:
        index: Slot number along the rack (0 at the most negative y).
        center: World position of the slot's centre on the rails' height (3,).
        half_width: Half the slot pitch, metres (a plate's centre must be within it).
    """

    index: int
    center: tuple[float, float, float]
    half_width: float

    @property
    def name(self) -> str:
        """Display name, e.g. ``slot_2``."""
        return f"slot_{self.index}"


def look_at_quat(eye: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Quaternion of a MuJoCo camera (looking along its -z, +y up) at ``eye`` facing ``target``."""
    forward = np.asarray(target, float) - np.asarray(eye, float)
    forward /= np.linalg.norm(forward)
    x = np.cross(forward, up)
    x /= np.linalg.norm(x)
    y = np.cross(x, forward)
    return matrix_to_quat(np.column_stack([x, y, -forward]))


class Scene:
    """A compiled scene: the model, its data, and what the objects in it are.

    Attributes:
        config: What it was built from.
        model: The compiled MjModel.
        data: Its MjData (owned by whoever runs the simulation thread).
        objects: Name -> SceneObject, in build order.
        slots: Rack slots (dishrack task; empty otherwise).
        hand: Finger pad dimensions.
        rack: Where the rack's parts are (dishrack task; None otherwise).
        stand: Where the plate stand's parts are (when a plate starts on it; None otherwise).
        initial_state: Full physics state after settling (``mjSTATE_INTEGRATION``).
    """

    def __init__(
        self,
        config: SceneConfig,
        model: mujoco.MjModel,
        objects: dict[str, SceneObject],
        slots: tuple[Slot, ...],
        hand: HandGeometry,
        rack: RackGeometry | None,
        stand: StandGeometry | None = None,
    ) -> None:
        self.config = config
        self.model = model
        self.data = mujoco.MjData(model)
        self.objects = objects
        self.slots = slots
        self.hand = hand
        self.rack = rack
        self.stand = stand
        self.tcp_site = model.site("tcp").id
        self.arm_qpos_adr = np.array(
            [model.jnt_qposadr[model.joint(f"joint{i}").id] for i in range(1, 8)]
        )
        self.arm_dof_adr = np.array(
            [model.jnt_dofadr[model.joint(f"joint{i}").id] for i in range(1, 8)]
        )
        self.finger_qpos_adr = np.array(
            [model.jnt_qposadr[model.joint(f"finger_{s}").id] for s in ("left", "right")]
        )
        self._body_to_object = {model.body(name).id: name for name in objects}
        names = tuple(objects)
        # Object index (into ``objects``) of every geom, -1 for robot, rack and table: what
        # segmentation images map to. Computed once; the model's tree does not change.
        self.geom_object_index = np.array(
            [
                -1 if (o := self.object_of_geom(g)) is None else names.index(o)
                for g in range(model.ngeom)
            ],
            dtype=np.int32,
        )
        self.initial_state = self._settle()
        self.reset()  # as every later reset leaves it: the settling's sleep state goes

    # ----- state -----------------------------------------------------------------------------
    def _settle(self) -> np.ndarray:
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, 0)
        # Hold the arm still with a joint PD while the objects drop into place.
        target = d.qpos[self.arm_qpos_adr].copy()
        for _ in range(int(SETTLE_SECONDS / m.opt.timestep)):
            q = d.qpos[self.arm_qpos_adr]
            v = d.qvel[self.arm_dof_adr]
            d.ctrl[:7] = 400.0 * (target - q) - 40.0 * v + d.qfrc_bias[self.arm_dof_adr]
            d.ctrl[7] = FINGER_OPEN_TARGET
            mujoco.mj_step(m, d)
        d.qvel[:] = 0.0
        d.time = 0.0
        mujoco.mj_forward(m, d)
        return self.get_state()

    def get_state(self) -> np.ndarray:
        """The full integration state (time, qpos, qvel, act, ctrl...) as a flat array."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        out = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, out, spec)
        return out

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state from :meth:`get_state` and recompute derived quantities: the data
        then steps on as a fresh one would, whatever it stepped through before."""
        # The state leaves out which bodies sleep and for how long they have been still.
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_setState(self.model, self.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)

    def reset(self) -> None:
        """Back to the settled initial state."""
        self.set_state(self.initial_state)

    # ----- queries -----------------------------------------------------------------------------
    def object(self, name: str) -> SceneObject:
        """Look up an object by name; unknown names list the valid ones."""
        try:
            return self.objects[name]
        except KeyError:
            raise UnknownObjectError(
                f"unknown object {name!r}: this scene has {', '.join(self.objects)}"
            ) from None

    def object_pose(self, name: str) -> np.ndarray:
        """World pose (4x4) of an object's body."""
        self.object(name)
        b = self.model.body(name).id
        return pose_from_pos_quat(self.data.xpos[b], self.data.xquat[b])

    def tcp_pose(self) -> np.ndarray:
        """World pose (4x4) of the tool-centre point."""
        t = np.eye(4)
        t[:3, :3] = self.data.site_xmat[self.tcp_site].reshape(3, 3)
        t[:3, 3] = self.data.site_xpos[self.tcp_site]
        return t

    def finger_opening(self) -> float:
        """Distance between the pads, metres (0 when closed on nothing)."""
        return float(self.data.qpos[self.finger_qpos_adr].sum())

    def object_of_body(self, body_id: int) -> str | None:
        """The object a body belongs to (walking up to the root child), or None."""
        m = self.model
        while body_id > 0:
            if body_id in self._body_to_object:
                return self._body_to_object[body_id]
            body_id = int(m.body_parentid[body_id])
        return None

    def object_of_geom(self, geom_id: int) -> str | None:
        """The object a geom belongs to, or None for the robot, rack and table."""
        return self.object_of_body(int(self.model.geom_bodyid[geom_id]))


def _configure(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    opt = spec.option
    opt.timestep = config.physics.timestep
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    opt.iterations = config.physics.iterations
    opt.noslip_iterations = config.physics.noslip_iterations
    spec.memory = ARENA_BYTES
    # The only sensors are the finger pads' taxels, read a few times a cycle: a step that
    # computed them would spend a fifth of a held step on it (TactileSensor.read computes them).
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    if config.physics.sleep:
        opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    vis = spec.visual
    vis.quality.offsamples = 0  # multisampling multiplies a frame's cost on a software renderer
    vis.quality.shadowsize = 0
    # Coarser tessellation of capsules and cylinders: the rack's hundreds of primitives render
    # faster on a software renderer, and at the policy's resolution the facets do not show.
    vis.quality.numslices = 12
    vis.quality.numstacks = 6
    vis.headlight.ambient = [0.45, 0.45, 0.45]
    vis.headlight.diffuse = [0.5, 0.5, 0.5]
    vis.headlight.specular = [0.0, 0.0, 0.0]
    vis.global_.offwidth = 1280
    vis.global_.offheight = 960
    light = spec.worldbody.add_light(name="sun", pos=[0.4, -0.3, 2.0], dir=[0.0, 0.2, -1.0])
    light.castshadow = False
    light.diffuse = [0.5, 0.5, 0.5]


def _add_cameras(spec: mujoco.MjSpec, hand_body: mujoco.MjsBody, config: SceneConfig) -> None:
    # Wrist camera: on the hand, offset along the closing axis and looking down the approach
    # axis, tilted back toward the fingers so the pads and a held object are in view.
    tilt = np.deg2rad(25.0)
    r = np.array(
        [
            [1.0, 0.0, 0.0],
            [0.0, -np.cos(tilt), -np.sin(tilt)],
            [0.0, np.sin(tilt), -np.cos(tilt)],
        ]
    )
    hand_body.add_camera(
        name="wrist", pos=[0.0, -0.11, 0.045], quat=matrix_to_quat(r).tolist(), fovy=70.0
    )
    if task_named(config.task).has_rack:
        # The plates lean with their faces towards +y: from the +y side the camera sees every
        # plate's face, where from the rack's middle it saw the backs of those right of it.
        cx, cy = config.rack.center
        eye, target = np.array([cx + 0.40, cy + 0.40, 0.85]), np.array([cx, cy, 0.14])
    else:
        eye, target = np.array([0.95, 0.0, 0.85]), np.array([0.5, 0.0, 0.03])
    spec.worldbody.add_camera(
        name="scene", pos=eye.tolist(), quat=look_at_quat(eye, target).tolist(), fovy=55.0
    )
    eye = np.array([1.35, -0.9, 0.9])
    spec.worldbody.add_camera(
        name="overview",
        pos=eye.tolist(),
        quat=look_at_quat(eye, np.array([0.35, 0.0, 0.2])).tolist(),
        fovy=50.0,
    )


def _lean_quat(lean_deg: float) -> np.ndarray:
    """Plate normal along world y, tilted by ``lean_deg`` about world x."""
    a = np.deg2rad(-90.0 + lean_deg)
    return np.array([np.cos(a / 2), np.sin(a / 2), 0.0, 0.0])


def _in_slot(plate: PlateSpec, rack: RackGeometry, slot: int, pitch: float):
    """A plate's start pose in a slot: its foot in the middle of the slot on the rails,
    leaning towards -y, clear of the tines by the foot and by the tine top.

    The lean is the smaller of PLATE_LEAN_DEG and the most the slot's width lets the plate
    lean without touching the tine top; a start inside a tine would be pushed out by the
    solver, in a narrow rack into the next slot.
    """
    free = pitch / 2 - RACK_TINE_RADIUS - START_TINE_GAP
    tine = rack.tine_top - rack.rail_height
    most = np.arctan2(max(free - plate.rim_radius, 0.0), tine)
    lean = min(np.deg2rad(PLATE_LEAN_DEG), most)
    above = plate_rest_height(plate, rack) - rack.rail_height  # centre above the rails' axis
    sx, sy, _ = rack.slot_centers[slot]
    pos = np.array(
        [sx, sy - above * np.sin(lean), rack.rail_height + above * np.cos(lean) + PLATE_DROP]
    )
    return pos, _lean_quat(np.rad2deg(lean))


def _on_stand(plate, stand: StandGeometry) -> tuple[np.ndarray, np.ndarray]:
    """A plate's start pose on the stand: rim on the rails, leaning a little short of the
    stand's lean, a few millimetres up."""
    lean = stand.lean - np.deg2rad(STAND_LEAN_SHORT_DEG)
    up = np.array([0.0, -np.sin(lean), np.cos(lean)])
    pos = np.asarray(stand.groove) + stand_rest_height(plate, stand) * up
    return pos + [0.0, 0.0, PLATE_DROP], _lean_quat(np.rad2deg(lean))


def physics_failure_reason(exc: mujoco.FatalError) -> str:
    """One line for an episode that ended because MuJoCo could not step it (a pile of
    objects beyond the arena, say). :meth:`Scene.set_state` recovers the data from it."""
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return f"{FailureMode.PHYSICS_FAILURE}: {first}"


@contextmanager
def physics_guard() -> Iterator[None]:
    """Run a block of physics; MuJoCo's fatal error leaves it as :class:`PhysicsFailure`, so
    callers outside ``pvp.sim`` name the project's error, never MuJoCo's."""
    try:
        yield
    except mujoco.FatalError as exc:
        raise PhysicsFailure(physics_failure_reason(exc)) from None


@dataclass(frozen=True)
class _Fixtures:
    """What a task's part of the scene added: its objects, and the rack's parts if any."""

    objects: dict[str, SceneObject]
    slots: tuple[Slot, ...] = ()
    rack: RackGeometry | None = None
    stand: StandGeometry | None = None


def _add_rack(spec: mujoco.MjSpec, config: SceneConfig) -> _Fixtures:
    """The dish rack, the plate stand when a plate starts on it, and the plates."""
    rack = add_dish_rack(spec, config.rack)
    if config.render_meshes:
        merge_for_rendering(spec, spec.body("rack"))
    half = config.rack.slot_pitch / 2
    slots = tuple(Slot(i, c, half) for i, c in enumerate(rack.slot_centers))
    stand = None
    if config.rack.table_plate is not None:
        stand = add_plate_stand(spec, config.rack.stand)
    objects: dict[str, SceneObject] = {}
    for plate, slot in zip(config.rack.plates, config.rack.plate_slots, strict=True):
        if plate.name == config.rack.table_plate:
            pos, quat = _on_stand(plate, stand)
        else:
            pos, quat = _in_slot(plate, rack, slot, config.rack.slot_pitch)
        body = add_plate(spec.worldbody, plate, pos, quat)
        if config.render_meshes:
            merge_for_rendering(spec, body)
        objects[plate.name] = SceneObject(plate.name, "plate", plate.colour, plate.rgba)
    return _Fixtures(objects, slots, rack, stand)


def _add_setting(spec: mujoco.MjSpec, config: SceneConfig, task: Task) -> _Fixtures:
    """The task's fixed setting of objects, as its record lists them."""
    colours = add_table_setting(spec, config.table)
    objects = {
        o.name: SceneObject(o.name, o.category, o.colour, colours[o.name], o.movable)
        for o in task.setting
    }
    return _Fixtures(objects)


def build_scene(config: SceneConfig | None = None) -> Scene:
    """Compile the scene described by ``config`` (the default dish rack when None)."""
    config = config or SceneConfig()
    spec = mujoco.MjSpec()
    spec.modelname = f"pvp_{config.task}"
    spec.compiler.degree = False  # every angle in this code base is in radians
    _configure(spec, config)
    add_table(spec)
    hand = HandGeometry()
    hand_body = add_panda(spec, hand=hand)
    _add_cameras(spec, hand_body, config)

    task = task_named(config.task)
    fixtures = _add_rack(spec, config) if task.has_rack else _add_setting(spec, config, task)

    spec.add_key(name="home")
    model = spec.compile()
    key_q = model.key_qpos[0].copy()
    # Objects start from their build poses; the arm starts at home, gripper open.
    key_q[: model.nq] = model.qpos0
    for i, q in enumerate(HOME_Q):
        key_q[model.jnt_qposadr[model.joint(f"joint{i + 1}").id]] = q
    for side in ("left", "right"):
        key_q[model.jnt_qposadr[model.joint(f"finger_{side}").id]] = FINGER_TRAVEL
    model.key_qpos[0] = key_q
    model.key_ctrl[0, 7] = FINGER_OPEN_TARGET
    return Scene(
        config, model, fixtures.objects, fixtures.slots, hand, fixtures.rack, fixtures.stand
    )
