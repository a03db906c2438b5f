"""Typed, validated configuration of the simulated world."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from pvp.errors import ConfigError
from pvp.tasks import DEFAULT_TASK, task_named
from pvp.words import counted

PREGRASP_OFFSET = 0.15  # m back along the approach: a plate withdrawn this far clears the tines
# How far to the side (|y|, from the robot's base) a rack slot may be: the Panda reaches the rim
# grasp and the pregrasp of a plate there, from its home posture (mink IK to 1 mm); 0.46 m is
# out of reach. Well inside the table's 0.9 m half-width.
MAX_SLOT_REACH_Y = 0.44


@dataclass(frozen=True)
class PlateSpec:
    """One plate: the paper's plates differ in diameter, mass, friction and colour.

    Attributes:
        name: Unique object name, e.g. ``"green_plate"``.
        colour: Colour word a query can match.
        rgba: Render colour.
        diameter: Outer diameter, metres.
        mass: kg.
        friction: Sliding friction coefficient of its surface.
        rim_radius: Radius of the rounded rim (half the rim thickness), metres.
    """

    name: str
    colour: str
    rgba: tuple[float, float, float, float]
    diameter: float = 0.22
    mass: float = 0.35
    friction: float = 0.5
    rim_radius: float = 0.007

    def __post_init__(self) -> None:
        if not 0.12 <= self.diameter <= 0.30:
            raise ConfigError(f"plate {self.name}: diameter must be in [0.12, 0.30] m")
        if self.mass <= 0:
            raise ConfigError(f"plate {self.name}: mass must be positive")
        if not 0.05 <= self.friction <= 2.0:
            raise ConfigError(f"plate {self.name}: friction must be in [0.05, 2.0]")
        if not 0.003 <= self.rim_radius <= 0.012:
            raise ConfigError(f"plate {self.name}: rim_radius must be in [0.003, 0.012] m")


DEFAULT_PLATES: tuple[PlateSpec, ...] = (
    PlateSpec("green_plate", "green", (0.25, 0.62, 0.3, 1.0), 0.22, 0.32, 0.5),
    PlateSpec("blue_plate", "blue", (0.2, 0.35, 0.8, 1.0), 0.24, 0.40, 0.45),
    PlateSpec("red_plate", "red", (0.78, 0.16, 0.14, 1.0), 0.21, 0.55, 0.3, 0.006),
    PlateSpec("wheat_straw_plate", "wheat-straw", (0.86, 0.78, 0.58, 1.0), 0.20, 0.22, 0.7),
)
"""The paper's plates: green and blue (ceramic-like), a red metal plate (heavier, slippery,
thinner rim) and a light wheat-straw plate (rougher)."""


# Colour words of numbered plates (:func:`numbered_plates`), each with its render colour; none
# is a word of the query grammar, and each is told apart from the others in the scene camera.
PLATE_PALETTE: tuple[tuple[str, tuple[float, float, float, float]], ...] = (
    ("green", (0.25, 0.62, 0.3, 1.0)),
    ("blue", (0.2, 0.35, 0.8, 1.0)),
    ("red", (0.78, 0.16, 0.14, 1.0)),
    ("yellow", (0.9, 0.8, 0.2, 1.0)),
    ("purple", (0.5, 0.25, 0.65, 1.0)),
    ("orange", (0.92, 0.5, 0.15, 1.0)),
    ("white", (0.93, 0.93, 0.9, 1.0)),
    ("black", (0.12, 0.12, 0.13, 1.0)),
    ("pink", (0.93, 0.55, 0.7, 1.0)),
    ("brown", (0.5, 0.33, 0.2, 1.0)),
    ("grey", (0.55, 0.56, 0.58, 1.0)),
    ("teal", (0.15, 0.55, 0.55, 1.0)),
)


def numbered_plates(sizes: Sequence[tuple[float, float]]) -> tuple[PlateSpec, ...]:
    """Plates of the given (diameter m, mass kg): ``plate_1``, ``plate_2``... in order, the
    k-th coloured by the k-th word of :data:`PLATE_PALETTE` (from the 13th on the colours
    repeat; the names stay unique), with :class:`PlateSpec`'s default friction and rim.

    Raises:
        ConfigError: A diameter or mass is out of range (the message names the plate).
    """
    plates = []
    for k, (diameter, mass) in enumerate(sizes):
        colour, rgba = PLATE_PALETTE[k % len(PLATE_PALETTE)]
        plates.append(PlateSpec(f"plate_{k + 1}", colour, rgba, float(diameter), float(mass)))
    return tuple(plates)


@dataclass(frozen=True)
class PlateStandConfig:
    """A holder on the table in which one plate stands instead of in its rack slot.

    A low base carries two rails along world y that the plate's rim rests on, as in the rack,
    a back block the plate's face leans on, and a low front block that keeps its foot from
    sliding off the rails. The plate leans towards -y, as the rack's plates do, so its top rim
    is grasped from above just as in a slot.

    Attributes:
        center: Middle of the groove between the blocks on the table (x, y), metres, in the
            robot's base frame.
        lean_deg: From vertical, the lean of a plate of the default rim resting in the groove
            (it sets where the back block stands; the physics decides each plate's lean).
    """

    center: tuple[float, float] = (0.52, -0.36)
    lean_deg: float = 12.0

    def __post_init__(self) -> None:
        if len(self.center) != 2:
            raise ConfigError("the plate stand's center must be two numbers (x, y) in metres")
        object.__setattr__(self, "center", tuple(map(float, self.center)))
        # A rim grasp approaches square to the leaning face, as far off vertical as the plate
        # leans; the planner allows 20 degrees.
        if not 6.0 <= self.lean_deg <= 18.0:
            raise ConfigError(
                f"the plate stand's lean_deg must be in [6, 18] degrees (got {self.lean_deg})"
            )


STAND_HALF_EXTENT = (0.10, 0.06)  # the stand's footprint (x, y) around its groove, metres
STAND_MAX_REACH = 0.75  # m from the robot's base, at most (the Panda reaches 0.855 m to its flange)
RACK_BASE_HALF_X = 0.11  # the rack's base, across the slots, metres
RACK_END_MARGIN = 0.02  # m of rack base beyond the first and last tine
STAND_CLEARANCE = 0.05  # m of free table between the stand and the rack, for the fingers
RACK_RAIL_OFFSET = 0.05  # x distance of each rail (and its row of tines) from the rack centre line
RACK_RAIL_HEIGHT = 0.045  # m: the rails' axis above the table
RACK_RAIL_RADIUS = 0.006
RACK_TINE_RADIUS = 0.004
RACK_TINE_HEIGHT = 0.11  # m the tines stand above the rails' axis
# Free play a plate needs between the tines of its slot, beyond its rim's thickness: 1.5 mm
# a side, so that it drops in and leans against one tine instead of wedging between both.
SLOT_CLEARANCE = 0.003


def min_slot_pitch(plate: PlateSpec) -> float:
    """The narrowest slot pitch a plate stands in: its rim's thickness, a tine's thickness
    (half of each of the two tines) and the clearance, metres."""
    return 2 * plate.rim_radius + 2 * RACK_TINE_RADIUS + SLOT_CLEARANCE


def spread_slots(num_plates: int, num_slots: int) -> tuple[int, ...]:
    """Slots for ``num_plates`` plates spread evenly across ``num_slots`` slots: the first
    and the last slot, the rest at equal steps rounded half up (one plate: the middle slot).

    Four plates in ten slots stand in 0, 3, 6 and 9; with as many plates as slots every slot
    is taken. Steps of at least one slot round to distinct slots.
    """
    if num_plates == 1:
        return ((num_slots - 1) // 2,)
    step = (num_slots - 1) / max(num_plates - 1, 1)
    return tuple(int(np.floor(i * step + 0.5)) for i in range(num_plates))


@dataclass(frozen=True)
class DishRackConfig:
    """A dish rack on the table: slots between tines along the world y axis.

    Attributes:
        num_slots: Number of slots.
        slot_pitch: Distance between slot centres, metres.
        center: Rack centre on the table (x, y), metres, in the robot's base frame.
        plates: The plates in the scene (at most one per slot).
        plate_slots: For each plate, the slot index it starts in (its own slot). None: the
            plates spread evenly across the rack (:func:`spread_slots`); the resolved slots
            are what the config holds (and a dataset stores) after construction.
        table_plate: The one plate that starts on the plate stand beside the rack instead,
            its own slot left free; None: every plate in its slot and no stand.
        stand: Where the plate stand is and how it holds the plate (built only when
            ``table_plate`` is set).
    """

    num_slots: int = 10
    slot_pitch: float = 0.04
    center: tuple[float, float] = (0.52, 0.0)
    plates: tuple[PlateSpec, ...] = DEFAULT_PLATES
    plate_slots: tuple[int, ...] | None = None
    table_plate: str | None = None
    stand: PlateStandConfig = field(default_factory=PlateStandConfig)

    def __post_init__(self) -> None:
        if self.num_slots < 1:
            raise ConfigError(
                f"num_slots must be a positive integer (got {self.num_slots}); try --slots 6"
            )
        if not 2 * RACK_TINE_RADIUS < self.slot_pitch <= 0.12:
            raise ConfigError(
                f"slot_pitch must be more than the tines' {2 * RACK_TINE_RADIUS} m and at most "
                f"0.12 m (got {self.slot_pitch})"
            )
        self._check_pitch_fits_plates()
        self._check_reach()
        self._resolve_plate_slots()
        names = [p.name for p in self.plates]
        if len(set(names)) != len(names):
            raise ConfigError("plate names must be unique")
        if self.table_plate is not None:
            if self.table_plate not in names:
                raise ConfigError(
                    f"table_plate {self.table_plate!r} is not a plate of the rack: "
                    f"choose one of {', '.join(names)}"
                )
            self._check_stand_place()

    def _check_reach(self) -> None:
        """The end slots are within the arm's reach."""
        end = abs(self.center[1]) + (self.num_slots - 1) * self.slot_pitch / 2
        if end > MAX_SLOT_REACH_Y + 1e-9:
            most = int((MAX_SLOT_REACH_Y - abs(self.center[1])) * 2 / self.slot_pitch + 1e-9) + 1
            raise ConfigError(
                f"{self.num_slots} slots put the end slots {end:.2f} m to the side, beyond the "
                f"arm's reach ({MAX_SLOT_REACH_Y} m); use at most {most} slots (--slots {most})"
            )

    def _resolve_plate_slots(self) -> None:
        """One slot per plate, each a slot of the rack: given, or spread evenly (None)."""
        if len(self.plates) > self.num_slots:
            raise ConfigError(
                f"{counted(len(self.plates), 'plate')} do not fit in "
                f"{counted(self.num_slots, 'slot')}, one plate a "
                f"slot: use at least --slots {len(self.plates)}, or fewer plates"
            )
        slots = self.plate_slots
        if slots is None:
            slots = spread_slots(len(self.plates), self.num_slots)
        object.__setattr__(self, "plate_slots", tuple(int(s) for s in slots))
        if len(self.plate_slots) != len(self.plates):
            raise ConfigError(
                f"plate_slots has {len(self.plate_slots)} entries for {len(self.plates)} plates"
            )
        for s in self.plate_slots:
            if not 0 <= s < self.num_slots:
                raise ConfigError(
                    f"slot {s} does not exist: valid slots are 0..{self.num_slots - 1}"
                )
        if len(set(self.plate_slots)) != len(self.plate_slots):
            raise ConfigError("two plates share a slot; give each plate its own slot")

    def _check_pitch_fits_plates(self) -> None:
        """Every plate fits between the tines of a slot: the thickest rim sets the limit."""
        if not self.plates:
            return
        thickest = max(self.plates, key=min_slot_pitch)
        least = np.ceil(min_slot_pitch(thickest) * 1000 - 1e-6) / 1000  # whole millimetres
        if self.slot_pitch < least - 1e-9:
            raise ConfigError(
                f"slot pitch {self.slot_pitch:.3f} m is too narrow for {thickest.name} (its rim "
                f"is {2000 * thickest.rim_radius:.0f} mm thick, the tines "
                f"{2000 * RACK_TINE_RADIUS:.0f} mm): the smallest pitch that fits it is "
                f"{least:.3f} m (--pitch {least:.3f})"
            )

    @property
    def half_length(self) -> float:
        """Half the rack base's length along world y, metres."""
        return self.num_slots * self.slot_pitch / 2 + RACK_END_MARGIN

    def _check_stand_place(self) -> None:
        """The stand stands on the table, within reach, and clear of the rack."""
        (sx, sy), (hx, hy) = self.stand.center, STAND_HALF_EXTENT
        gap_x = abs(sx - self.center[0]) - hx - RACK_BASE_HALF_X
        gap_y = abs(sy - self.center[1]) - hy - self.half_length
        if max(gap_x, gap_y) < STAND_CLEARANCE:
            raise ConfigError(
                f"the plate stand at ({sx:.2f}, {sy:.2f}) is within {STAND_CLEARANCE * 100:.0f}"
                " cm of the rack; move its center beyond the rack's end"
            )
        if not (0.3 <= np.hypot(sx, sy) <= STAND_MAX_REACH and sx > 0.2):
            raise ConfigError(
                f"the plate stand at ({sx:.2f}, {sy:.2f}) is out of reach: put its center "
                f"in front of the robot, 0.3 to {STAND_MAX_REACH} m from its base"
            )


@dataclass(frozen=True)
class TableConfig:
    """Setting a table: a bowl that belongs on a plate, a cup that belongs on a coaster.

    Positions are (x, y) on the table in the robot's base frame, metres.
    """

    plate_xy: tuple[float, float] = (0.5, -0.12)
    coaster_xy: tuple[float, float] = (0.5, 0.14)
    bowl_diameter: float = 0.15
    cup_diameter: float = 0.08
    cup_height: float = 0.10

    def __post_init__(self) -> None:
        if not 0.10 <= self.bowl_diameter <= 0.2:
            raise ConfigError("bowl_diameter must be in [0.10, 0.20] m")
        if not 0.05 <= self.cup_diameter <= 0.10:
            raise ConfigError("cup_diameter must be in [0.05, 0.10] m")
        if not 0.06 <= self.cup_height <= 0.14:
            raise ConfigError("cup_height must be in [0.06, 0.14] m")


DepthModel = Literal["ideal", "pixel-noise", "stereo"]
DEPTH_MODELS: tuple[str, ...] = ("ideal", "pixel-noise", "stereo")


@dataclass(frozen=True)
class StereoConfig:
    """An active stereo camera of the Intel D435 class (``pvp/sim/depth_model.py`` cites the
    source of each value).

    The matcher works on the imagers' own pixels, which the rendered image only resamples:
    the subpixel error, the matching window and the edge step are in the sensor's pixels.

    Attributes:
        baseline: Distance between the two imagers, metres (the D435's 50 mm). The second
            imager sits this far along the reference image's +x (to its right).
        sensor_focal: Focal length of the imagers in their own pixels: the D435 at 848 x 480,
            half the width over tan(HFOV / 2) with its HFOV of about 90 degrees.
        subpixel_sigma: RMS disparity error on a textured surface, sensor pixels.
        window: Side of the square matching window, sensor pixels (odd).
        edge_jump: A disparity step between neighbouring pixels larger than this (sensor
            pixels) is a depth discontinuity.
        max_incidence_deg: Surfaces seen more obliquely than this (angle between the
            surface normal and the view ray) return no depth.
    """

    baseline: float = 0.050
    sensor_focal: float = 424.0
    subpixel_sigma: float = 0.08
    window: int = 7
    edge_jump: float = 1.0
    max_incidence_deg: float = 80.0

    def __post_init__(self) -> None:
        if not 0.01 <= self.baseline <= 0.5:
            raise ConfigError(f"stereo baseline must be in [0.01, 0.5] m (got {self.baseline})")
        if not 100.0 <= self.sensor_focal <= 2000.0:
            raise ConfigError(
                f"stereo sensor_focal must be in [100, 2000] pixels (got {self.sensor_focal})"
            )
        if not 0.0 <= self.subpixel_sigma <= 1.0:
            raise ConfigError(
                f"stereo subpixel_sigma must be in [0, 1] pixel (got {self.subpixel_sigma})"
            )
        if self.window not in (3, 5, 7, 9, 11, 13, 15):
            raise ConfigError(f"stereo window must be odd, 3 to 15 pixels (got {self.window})")
        if not 0.1 <= self.edge_jump <= 10.0:
            raise ConfigError(
                f"stereo edge_jump must be in [0.1, 10] pixels (got {self.edge_jump})"
            )
        if not 45.0 <= self.max_incidence_deg <= 90.0:
            raise ConfigError(
                f"stereo max_incidence_deg must be in [45, 90] (got {self.max_incidence_deg})"
            )


@dataclass(frozen=True)
class CameraConfig:
    """The fixed scene RGB-D camera and the sensing errors that make CCG and TR matter.

    Attributes:
        width: Image width, pixels.
        height: Image height, pixels.
        depth_model: How depth is sensed: ``"stereo"`` (an active stereo camera, see
            :mod:`pvp.sim.depth_model`), ``"pixel-noise"`` (independent normal noise of
            ``depth_noise`` on every pixel) or ``"ideal"`` (the rendered depth). The
            calibration error applies to all three.
        depth_noise: Standard deviation of the ``pixel-noise`` model's noise, metres.
        stereo: The ``stereo`` model's camera.
        extrinsic_translation_error: Std of the calibration error in position, metres, per axis.
        extrinsic_rotation_error_deg: Std of the calibration error in rotation, degrees.
    """

    width: int = 480
    height: int = 360
    depth_model: DepthModel = "stereo"
    depth_noise: float = 0.002
    stereo: StereoConfig = field(default_factory=StereoConfig)
    extrinsic_translation_error: float = 0.002
    extrinsic_rotation_error_deg: float = 0.2

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 1280 and 16 <= self.height <= 960):
            raise ConfigError("camera width/height must be within 16..1280 x 16..960 pixels")
        if self.depth_model not in DEPTH_MODELS:
            raise ConfigError(
                f"unknown depth model {self.depth_model!r}: choose one of {', '.join(DEPTH_MODELS)}"
            )
        for name in ("depth_noise", "extrinsic_translation_error", "extrinsic_rotation_error_deg"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} must be >= 0")


@dataclass(frozen=True)
class PhysicsConfig:
    """Solver settings (``docs/physics.md`` gives the reason for each).

    Attributes:
        timestep: Physics step, seconds (500 Hz or faster).
        iterations: Newton solver iterations per step.
        noslip_iterations: No-slip iterations per step (without them a grasp creeps).
        sleep: Let a body at rest sleep (MuJoCo's island sleeping): no dynamics and no
            contacts of its own until something awake touches it. The arm never sleeps; the
            plates standing in the rack, most of every cycle, do.
    """

    timestep: float = 0.002
    iterations: int = 100
    noslip_iterations: int = 10
    sleep: bool = True

    def __post_init__(self) -> None:
        if not 0.0005 <= self.timestep <= 0.002:
            raise ConfigError("timestep must be in [0.0005, 0.002] s (500 Hz or faster)")
        if self.iterations < 1 or self.noslip_iterations < 0:
            raise ConfigError("iterations must be >= 1 and noslip_iterations >= 0")


@dataclass(frozen=True)
class SceneConfig:
    """Everything needed to build a scene.

    Attributes:
        task: ``"dishrack"`` or ``"table"``.
        rack: Dish-rack layout (used by the dishrack task).
        table: Table-setting layout (used by the table task).
        camera: Scene camera and its errors.
        physics: Solver settings.
        wrist_size: Wrist camera resolution (square), pixels.
        render_meshes: Draw each plate and the rack as one mesh per colour in place of
            their many collision primitives (``pvp.sim.render_mesh``): the same surfaces
            at less than half the cost of a wrist frame. Collisions never see these meshes.
    """

    task: str = DEFAULT_TASK
    rack: DishRackConfig = field(default_factory=DishRackConfig)
    table: TableConfig = field(default_factory=TableConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    wrist_size: int = 128
    render_meshes: bool = True

    def __post_init__(self) -> None:
        task = task_named(self.task)
        if not 32 <= self.wrist_size <= 512:
            raise ConfigError("wrist_size must be in [32, 512] pixels")
        if not task.has_rack and self.rack.table_plate is not None:
            raise ConfigError(
                f"table_plate is a dish-rack setting; the {self.task} task has no plate stand"
            )
