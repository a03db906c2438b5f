"""The tableware and furniture of the scenes, built from MuJoCo primitives: plates, a dish
rack, a bowl, a cup, a coaster and the table.

Plates are made of many primitives because a plain cylinder never settles in a slot (it rocks
on the rails and balances on its flat edge). A rim of capsules gives a rounded edge that rolls
into the slot, a band of boxes gives the finger pads a flat face with many contacts (and so a
tactile patch), and a thin core closes the disc.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pvp.sim.config import (
    RACK_BASE_HALF_X,
    RACK_RAIL_HEIGHT,
    RACK_RAIL_OFFSET,
    RACK_RAIL_RADIUS,
    RACK_TINE_HEIGHT,
    RACK_TINE_RADIUS,
    STAND_HALF_EXTENT,
    DishRackConfig,
    PlateSpec,
    PlateStandConfig,
    TableConfig,
)

OBJECT_CONTYPE = 1
OBJECT_CONAFFINITY = 1
RACK_RGBA = (0.62, 0.64, 0.68, 1.0)
TABLE_RGBA = (0.55, 0.42, 0.3, 1.0)
RIM_SEGMENTS = 24
PLATE_BAND_WIDTH = 0.028  # radial width of the flat band the finger pads grip, metres
PLATE_CORE_HALF = 0.4  # the core disc's half-thickness, as a fraction of the rim radius
VESSEL_SEGMENTS = 32  # sides of a bowl's or cup's polygonal wall (see _Vessel)
VESSEL_BOTTOM_HALF = 0.004  # half the thickness of a vessel's bottom disc, metres


def _object_geom(body: mujoco.MjsBody, friction: float, **kwargs) -> mujoco.MjsGeom:
    geom = body.add_geom(**kwargs)
    geom.contype = OBJECT_CONTYPE
    geom.conaffinity = OBJECT_CONAFFINITY
    geom.condim = 3
    geom.friction = [friction, 0.005, 0.0001]
    geom.group = 0
    return geom


def _quat_z(angle: float) -> list[float]:
    return [float(np.cos(angle / 2)), 0.0, 0.0, float(np.sin(angle / 2))]


def _set_disc_inertia(body: mujoco.MjsBody, mass: float, radius: float, half_h: float) -> None:
    body.mass = mass
    body.ipos = [0.0, 0.0, 0.0]
    ixx = mass * (3 * radius**2 + (2 * half_h) ** 2) / 12.0
    body.inertia = [ixx, ixx, mass * radius**2 / 2.0]
    body.explicitinertial = True


def add_plate(
    parent: mujoco.MjsBody, plate: PlateSpec, pos: np.ndarray, quat: np.ndarray
) -> mujoco.MjsBody:
    """A free plate; its local z is the plate's normal, local x-y its face plane."""
    body = parent.add_body(name=plate.name, pos=list(pos), quat=list(quat))
    body.add_freejoint(name=f"{plate.name}_free")
    radius = plate.diameter / 2.0
    rc = plate.rim_radius
    ring = radius - rc  # radius of the rim capsules' axis
    band = PLATE_BAND_WIDTH
    rgba = list(plate.rgba)
    angles = np.linspace(0.0, 2 * np.pi, RIM_SEGMENTS, endpoint=False)
    step = 2 * np.pi / RIM_SEGMENTS
    for k, phi in enumerate(angles):
        a, b = phi - step / 2, phi + step / 2
        _object_geom(
            body,
            plate.friction,
            name=f"{plate.name}_rim{k}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[rc, 0, 0],
            fromto=[ring * np.cos(a), ring * np.sin(a), 0, ring * np.cos(b), ring * np.sin(b), 0],
            rgba=rgba,
        )
        # Each band box is as wide as its sector at the band's outer edge, so neighbours
        # overlap towards the centre and leave no notch beside the rim for a fingertip to jam
        # in. The band is a hair thinner than the rim, so a pinch on the rim's crown touches
        # the band as well and the tactile patch covers both.
        r_mid = ring - band / 2
        _object_geom(
            body,
            plate.friction,
            name=f"{plate.name}_band{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[band / 2, ring * np.tan(step / 2) + 0.0005, rc * 0.995],
            pos=[r_mid * np.cos(phi), r_mid * np.sin(phi), 0],
            quat=_quat_z(phi),
            rgba=rgba,
        )
    _object_geom(
        body,
        plate.friction,
        name=f"{plate.name}_core",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[ring - band + 0.002, rc * PLATE_CORE_HALF, 0],
        rgba=rgba,
    )
    _set_disc_inertia(body, plate.mass, radius, rc)
    return body


@dataclass(frozen=True)
class RackGeometry:
    """Where the rack's parts ended up, in world coordinates (metres)."""

    slot_centers: tuple[tuple[float, float, float], ...]  # (x, y, rail height) per slot
    rail_offset: float  # x distance of each rail from the rack centre line
    rail_height: float
    rail_radius: float
    tine_top: float


def add_dish_rack(spec: mujoco.MjSpec, cfg: DishRackConfig) -> RackGeometry:
    """A fixed dish rack: a base, two rails along world y, and tines between slots."""
    cx, cy = cfg.center
    rack = spec.worldbody.add_body(name="rack", pos=[cx, cy, 0.0])
    half_len = cfg.half_length
    rail_dx, rail_z, rail_r = RACK_RAIL_OFFSET, RACK_RAIL_HEIGHT, RACK_RAIL_RADIUS
    tine_r, tine_h = RACK_TINE_RADIUS, RACK_TINE_HEIGHT
    rgba = list(RACK_RGBA)
    _object_geom(
        rack,
        0.5,
        name="rack_base",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[RACK_BASE_HALF_X, half_len, 0.005],
        pos=[0, 0, 0.005],
        rgba=rgba,
    )
    for side, sx in (("front", 1.0), ("back", -1.0)):
        x = sx * rail_dx
        _object_geom(
            rack,
            0.5,
            name=f"rack_rail_{side}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[rail_r, 0, 0],
            fromto=[x, -half_len, rail_z, x, half_len, rail_z],
            rgba=rgba,
        )
        for end, sy in (("a", -1.0), ("b", 1.0)):
            _object_geom(
                rack,
                0.5,
                name=f"rack_post_{side}_{end}",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                size=[rail_r, 0, 0],
                fromto=[x, sy * half_len, 0.01, x, sy * half_len, rail_z],
                rgba=rgba,
            )
        for k in range(cfg.num_slots + 1):
            y = (k - cfg.num_slots / 2) * cfg.slot_pitch
            _object_geom(
                rack,
                0.5,
                name=f"rack_tine_{side}_{k}",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                size=[tine_r, 0, 0],
                fromto=[x, y, rail_z, x, y, rail_z + tine_h],
                rgba=rgba,
            )
    centers = tuple(
        (cx, cy + (k + 0.5 - cfg.num_slots / 2) * cfg.slot_pitch, rail_z)
        for k in range(cfg.num_slots)
    )
    return RackGeometry(centers, rail_dx, rail_z, rail_r, rail_z + tine_h)


def plate_rest_height(plate: PlateSpec, rack: RackGeometry) -> float:
    """Height of a plate's centre when its rim rests on both rails (the rack's geometry)."""
    reach = plate.diameter / 2 + rack.rail_radius
    return rack.rail_height + float(np.sqrt(reach**2 - rack.rail_offset**2))


def slot_max_lean(rack: DishRackConfig) -> float:
    """The furthest from vertical (radians) a plate of ``rack`` can rest in one of its slots:
    its rim's foot on the rails against one tine, its face on the top of the tine across.

    In the plane of a row of tines: with the foot's rim axis a distance ``a`` across from the
    far tine's top and ``b`` below it, the face touches that top when
    ``a cos(lean) - b sin(lean)`` equals the tine's radius plus the face's half-thickness. The
    tine's top meets a plate near its centre, on the thin core, and the thinnest rim leans
    furthest.
    """

    def lean(plate: PlateSpec) -> float:
        rc = plate.rim_radius
        a = rack.slot_pitch - RACK_TINE_RADIUS - rc
        b = RACK_TINE_HEIGHT - rc - RACK_RAIL_RADIUS
        reach = RACK_TINE_RADIUS + rc * PLATE_CORE_HALF
        return float(np.arccos(min(reach / np.hypot(a, b), 1.0)) - np.arctan2(b, a))

    return max(0.0, max(lean(p) for p in rack.plates))


STAND_RGBA = (0.36, 0.38, 0.42, 1.0)
STAND_BASE_TOP = 0.014  # m: the base's top face
STAND_RAIL_RADIUS = 0.006
STAND_RAIL_OFFSET = 0.045  # x distance of each rail from the groove's middle line, metres
STAND_BACK_TOP = 0.07  # m: the top edge of the back block, which the plate's face leans on
STAND_FRONT_TOP = 0.035  # m: the top of the front block, which stops the plate's foot
STAND_BLOCK_HALF_Y = 0.01  # half the blocks' thickness along y, metres
STAND_BACK_HALF_X = 0.09  # as wide as a plate is at the back block's height
STAND_FRONT_HALF_X = 0.06
STAND_FRONT_FACE = 0.008  # m: y of the front block's inner face beyond the groove's middle


@dataclass(frozen=True)
class StandGeometry:
    """Where the plate stand's parts ended up, in world coordinates (metres).

    Attributes:
        groove: The middle of the groove, on the rails' axis (3,).
        rail_offset: x distance of each rail from the groove's middle line.
        rail_radius: The rails' radius.
        lean: The lean it was made for, radians from vertical, the top towards -y.
        top: Height of the stand's highest point.
    """

    groove: tuple[float, float, float]
    rail_offset: float
    rail_radius: float
    lean: float
    top: float


def _back_block_face(lean: float) -> float:
    """y of the back block's inner face, relative to the groove's middle, for a plate of the
    default size to rest leaning ``lean``: its rim on the rails, its foot against the front
    block, its face on the back block's top edge."""
    plate = PlateSpec("nominal", "", (0.0, 0.0, 0.0, 1.0))
    radius, rim = plate.diameter / 2, plate.rim_radius
    centre_y = STAND_FRONT_FACE - rim - (radius - rim) * np.sin(lean)
    above_rails = np.sqrt((radius + STAND_RAIL_RADIUS) ** 2 - STAND_RAIL_OFFSET**2)
    centre_z = STAND_BASE_TOP + STAND_RAIL_RADIUS + np.cos(lean) * above_rails
    return centre_y - (rim + np.sin(lean) * (STAND_BACK_TOP - centre_z)) / np.cos(lean)


def add_plate_stand(spec: mujoco.MjSpec, cfg: PlateStandConfig) -> StandGeometry:
    """A fixed plate stand: a base, two short rails along world y, and a back and a front
    block across the groove (see :class:`~pvp.sim.config.PlateStandConfig`)."""
    sx, sy = cfg.center
    lean = np.deg2rad(cfg.lean_deg)
    body = spec.worldbody.add_body(name="plate_stand", pos=[sx, sy, 0.0])
    hx, hy = STAND_HALF_EXTENT
    rgba = list(STAND_RGBA)
    rail_z = STAND_BASE_TOP + STAND_RAIL_RADIUS
    boxes = {
        "base": ((hx, hy, STAND_BASE_TOP / 2), (0.0, 0.0, STAND_BASE_TOP / 2)),
        "back": (
            (STAND_BACK_HALF_X, STAND_BLOCK_HALF_Y, (STAND_BACK_TOP - STAND_BASE_TOP) / 2),
            (
                0.0,
                _back_block_face(lean) - STAND_BLOCK_HALF_Y,
                (STAND_BACK_TOP + STAND_BASE_TOP) / 2,
            ),
        ),
        "front": (
            (STAND_FRONT_HALF_X, STAND_BLOCK_HALF_Y, (STAND_FRONT_TOP - STAND_BASE_TOP) / 2),
            (
                0.0,
                STAND_FRONT_FACE + STAND_BLOCK_HALF_Y,
                (STAND_FRONT_TOP + STAND_BASE_TOP) / 2,
            ),
        ),
    }
    for part, (size, pos) in boxes.items():
        _object_geom(
            body,
            0.5,
            name=f"stand_{part}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=list(size),
            pos=list(pos),
            rgba=rgba,
        )
    for side, x in (("front", STAND_RAIL_OFFSET), ("back", -STAND_RAIL_OFFSET)):
        _object_geom(
            body,
            0.5,
            name=f"stand_rail_{side}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[STAND_RAIL_RADIUS, 0, 0],
            fromto=[x, -hy, rail_z, x, hy, rail_z],
            rgba=rgba,
        )
    return StandGeometry(
        (sx, sy, rail_z), STAND_RAIL_OFFSET, STAND_RAIL_RADIUS, lean, STAND_BACK_TOP
    )


def stand_rest_height(plate: PlateSpec, stand: StandGeometry) -> float:
    """Distance of a plate's centre from the groove's middle when its rim rests on both of
    the stand's rails (upright; the lean tilts it about the groove)."""
    reach = plate.diameter / 2 + stand.rail_radius
    return float(np.sqrt(reach**2 - stand.rail_offset**2))


def add_table(spec: mujoco.MjSpec) -> None:
    """The table the robot stands on; its top surface is z = 0."""
    top = spec.worldbody.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.8, 0.9, 0.02],
        pos=[0.45, 0.0, -0.02],
        rgba=list(TABLE_RGBA),
    )
    top.contype = OBJECT_CONTYPE
    top.conaffinity = OBJECT_CONAFFINITY
    top.friction = [0.6, 0.005, 0.0001]


def add_flat_plate(
    spec: mujoco.MjSpec, name: str, colour_rgba: tuple, xy: tuple[float, float], diameter: float
) -> mujoco.MjsBody:
    """A dinner plate lying on the table (a target for the bowl), free to slide."""
    body = spec.worldbody.add_body(name=name, pos=[xy[0], xy[1], 0.006])
    body.add_freejoint(name=f"{name}_free")
    r = diameter / 2
    _object_geom(
        body,
        0.6,
        name=f"{name}_core",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[r, 0.006, 0],
        rgba=list(colour_rgba),
    )
    _set_disc_inertia(body, 0.45, r, 0.006)
    return body


def add_coaster(spec: mujoco.MjSpec, xy: tuple[float, float], rgba: tuple) -> None:
    """A coaster fixed to the table (a target for the cup)."""
    body = spec.worldbody.add_body(name="coaster", pos=[xy[0], xy[1], 0.0])
    _object_geom(
        body,
        0.8,
        name="coaster_geom",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.05, 0.003, 0],
        pos=[0, 0, 0.003],
        rgba=list(rgba),
    )


def add_vessel(
    spec: mujoco.MjSpec,
    name: str,
    rgba: tuple,
    pos: tuple[float, float, float],
    diameter: float,
    height: float,
    wall: float,
    mass: float,
    flare: float,
    segments: int = VESSEL_SEGMENTS,
) -> mujoco.MjsBody:
    """An open vessel (bowl or cup): a polygonal wall of boxes, a rounded lip and a bottom.

    ``flare`` tilts the walls outward (radians): a bowl flares, a cup does not. The body's
    origin is the bottom centre; the lip is at ``height``, ``diameter`` is the lip's outer
    diameter and ``wall`` the wall's thickness normal to its faces. See :class:`_Vessel` for
    how the wall is built.
    """
    body = spec.worldbody.add_body(name=name, pos=list(pos))
    body.add_freejoint(name=f"{name}_free")
    shape = _Vessel(diameter / 2, height, wall, flare, segments)
    for k in range(segments):
        _add_wall_side(body, name, rgba, shape, k)
        _add_lip_segment(body, name, rgba, shape, k)
    _object_geom(
        body,
        0.6,
        name=f"{name}_bottom",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[shape.mid(0.0) + shape.half_t, VESSEL_BOTTOM_HALF, 0],
        pos=[0, 0, VESSEL_BOTTOM_HALF],
        rgba=list(rgba),
    )
    body.mass = mass
    body.ipos = [0.0, 0.0, height * 0.4]
    i_xx = mass * (shape.r_top**2 / 2 + height**2 / 6)
    body.inertia = [i_xx, i_xx, mass * shape.r_top**2 * 0.8]
    body.explicitinertial = True
    return body


@dataclass(frozen=True)
class _Vessel:
    """The wall of a vessel: ``segments`` boxes, the sides of a regular polygonal frustum.

    Each box is as wide as its side is at the lip, so the outer faces meet there without
    gaps. A flared side narrows downwards, where neighbouring boxes overlap and stand proud of
    each other by up to ``(r_top - r) * tan(pi / n) * sin(2 pi / n)``. A finger pad (18 mm
    wide) bridging two sides sits at most ``9 mm * tan(pi / n)`` off the surface: with 32
    sides, inside the tactile membrane's depth, as on a round vessel. Boxes rather than convex
    meshes, because MuJoCo's tactile sensor ignores mesh geoms. The wall stands on the bottom
    disc, which alone touches the support: a wall reaching down to it would rest on many
    edges at once, each a contact the solver pays for.
    """

    r_top: float  # outer radius at the lip
    height: float
    wall: float
    flare: float
    segments: int

    @property
    def half_t(self) -> float:
        """Half the wall's horizontal thickness."""
        return self.wall / (2 * np.cos(self.flare))

    @property
    def ring(self) -> float:
        """Radius of the wall's mid-surface at the lip (tangent distance of the sides)."""
        return self.r_top - self.half_t

    @property
    def foot(self) -> float:
        """Height where the wall starts: inside the bottom disc."""
        return VESSEL_BOTTOM_HALF

    def mid(self, z: float) -> float:
        """Radius of the wall's mid-surface at height ``z``."""
        return self.ring - (self.height - z) * np.tan(self.flare)


def _add_wall_side(body: mujoco.MjsBody, name: str, rgba: tuple, shape: _Vessel, k: int) -> None:
    """The k-th side of the wall: a box turned to its place and tilted outward by the flare."""
    tan_half = np.tan(np.pi / shape.segments)
    phi = k * (2 * np.pi / shape.segments)
    z_c = (shape.foot + shape.height) / 2
    # Rotate about z by phi, then tilt the wall outward about the tangent (local y) axis:
    # a positive turn about y takes the box's long axis from +z towards +x (radially out).
    flare = shape.flare
    quat = _quat_mul(
        np.array(_quat_z(phi)), np.array([np.cos(flare / 2), 0.0, np.sin(flare / 2), 0.0])
    )
    _object_geom(
        body,
        0.6,
        name=f"{name}_wall{k}",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[
            shape.wall / 2,
            shape.r_top * tan_half + 0.0002,
            (shape.height - shape.foot) / (2 * np.cos(flare)),
        ],
        pos=[shape.mid(z_c) * np.cos(phi), shape.mid(z_c) * np.sin(phi), z_c],
        quat=quat.tolist(),
        rgba=list(rgba),
    )


def _add_lip_segment(body: mujoco.MjsBody, name: str, rgba: tuple, shape: _Vessel, k: int) -> None:
    """The lip along the k-th side's top edge, flush with both faces of the wall.

    A chord between the polygon's corners instead would stand proud of the inner face by
    ``ring * (1 - cos(pi / n))`` mid-side, and a pad lying on that face would touch only
    the lip.
    """
    ring = shape.ring
    tan_half = np.tan(np.pi / shape.segments)
    phi = k * (2 * np.pi / shape.segments)
    centre = ring * np.array([np.cos(phi), np.sin(phi)])
    along = ring * tan_half * np.array([-np.sin(phi), np.cos(phi)])
    _object_geom(
        body,
        0.6,
        name=f"{name}_lip{k}",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[shape.wall / 2, 0, 0],
        fromto=[*(centre - along), shape.height, *(centre + along), shape.height],
        rgba=list(rgba),
    )


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def add_table_setting(spec: mujoco.MjSpec, cfg: TableConfig) -> dict[str, tuple]:
    """Bowl on a plate, cup on a coaster: where they belong. Returns name -> rgba."""
    colours = {
        "dinner_plate": (0.95, 0.95, 0.92, 1.0),
        "bowl": (0.85, 0.55, 0.2, 1.0),
        "cup": (0.2, 0.5, 0.75, 1.0),
        "coaster": (0.3, 0.2, 0.15, 1.0),
    }
    add_flat_plate(spec, "dinner_plate", colours["dinner_plate"], cfg.plate_xy, 0.26)
    add_coaster(spec, cfg.coaster_xy, colours["coaster"])
    add_vessel(
        spec,
        "bowl",
        colours["bowl"],
        (cfg.plate_xy[0], cfg.plate_xy[1], 0.0125),
        cfg.bowl_diameter,
        0.06,
        0.008,
        0.30,
        flare=0.45,
    )
    add_vessel(
        spec,
        "cup",
        colours["cup"],
        (cfg.coaster_xy[0], cfg.coaster_xy[1], 0.0065),
        cfg.cup_diameter,
        cfg.cup_height,
        0.006,
        0.25,
        flare=0.0,
    )
    return colours
