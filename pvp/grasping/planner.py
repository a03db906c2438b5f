"""Language-specified grasp planning (PvP Section III-A), end to end on one RGB-D frame.

Text query -> selected objects -> their masks -> point cloud from the (noisy, miscalibrated)
depth image -> L antipodal candidates on every movable object (the Contact-GraspNet stand-in)
-> pruned to the selected masks (K <= L) -> one chosen at random, with its pregrasp.

The planner only sees what the camera sees: the point cloud is built with the camera pose the
frame *believes* (``RGBDFrame.cam_to_world``, calibration error included), so the grasp it
returns carries the sensing errors into the physics, which is what CCG and TR are for.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from pvp.errors import ConfigError
from pvp.grasping.antipodal import (
    GraspPlan,
    GraspSamplerConfig,
    NoGraspError,
    choose_index,
    prune_to_masks,
    sample_grasps,
)
from pvp.grasping.pointcloud import (
    CameraIntrinsics,
    camera_position,
    depth_to_points,
    drop_depth_discontinuities,
    estimate_normals,
)
from pvp.grasping.query import describe_scene, select_objects
from pvp.se3 import pregrasp_of
from pvp.sim.config import PREGRASP_OFFSET, DishRackConfig, SceneConfig
from pvp.sim.labels import SceneObject
from pvp.sim.panda import hand_boxes
from pvp.sim.tableware import slot_max_lean
from pvp.tasks import task_named

logger = logging.getLogger(__name__)


def _default_sampler() -> GraspSamplerConfig:
    # A single view of a plate in a packed rack: the back face is hidden (assume 15 mm), the
    # hand may only open to the rim's width plus clearance, and a 4 x 4 pad grid on a cloud
    # seen at about 2.5 mm spacing is seldom full: half of it counts as a real face. The
    # clearance is 5 mm and 8 mm more per finger for the errors of a single, miscalibrated
    # view; the hand opens that far, and the collision check covers the whole hand there.
    # Beside a taller plate the hand may stop as little as 8 mm past the rim, the pads' top
    # rows then above it: a shallower grasp beats none.
    return GraspSamplerConfig(
        num_candidates=64,
        max_attempts=1500,
        occluded_thickness=0.015,
        opening="fit",
        width_clearance=0.026,
        min_pad_fill=0.5,
        shallowest_depth=0.008,
        pregrasp_offset=PREGRASP_OFFSET,
        hand_boxes=hand_boxes(),
    )


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of :func:`plan_grasp`.

    Attributes:
        sampler: The antipodal sampler's settings (L is ``sampler.num_candidates``).
        min_height: Points below this world height (m) are the table and ignored.
        normal_neighbours: Neighbours per point for the PCA normals.
        min_hits: Projected points (of the two contacts and the TCP) that must land on a
            selected mask for a candidate to survive pruning.
        max_balance_offset: Largest distance (m), along the grasp's x axis, between the
            grasp and the middle of the object's seen extent along that axis; K counts the
            candidates that pass both this and the mask test.
        discontinuity_jump: Pixels whose 3 x 3 neighbourhood spans more depth than this (m)
            are dropped before planning (flying pixels at edges). Well above what the
            sensor's noise spans on one surface (a few mm at the rack) and below the
            spacing of neighbouring plates (a slot's pitch).
    """

    sampler: GraspSamplerConfig = field(default_factory=_default_sampler)
    min_height: float = 0.02
    normal_neighbours: int = 16
    min_hits: int = 2
    max_balance_offset: float = 0.03
    discontinuity_jump: float = 0.02

    def __post_init__(self) -> None:
        if not 3 <= self.normal_neighbours <= 64:
            raise ConfigError(f"normal_neighbours must be in [3, 64], got {self.normal_neighbours}")
        if not 1 <= self.min_hits <= 3:
            raise ConfigError(f"min_hits must be 1, 2 or 3, got {self.min_hits}")
        if not 0.0 < self.discontinuity_jump <= 1.0:
            raise ConfigError(
                f"discontinuity_jump must be in (0, 1] m, got {self.discontinuity_jump}"
            )


def table_planner() -> PlannerConfig:
    """Planner settings for the table task: rim grasps on a flared bowl and an upright cup.

    A pad pair only lies flat on a vessel's wall when the closing axis follows the wall's
    normal, and the approach is then perpendicular to it: tilted from vertical by the wall's
    flare (the bowl's is about 26 degrees). The rack's 20-degree limit leaves only grasps whose
    closing axis crosses the bowl's wall 10 degrees or more off its normal, which the pads
    touch at one edge each (TR reads partial contact and rarely recovers). 35 degrees lets the
    approach follow the wall.

    The closing axis follows the estimated normal at the seed, so normal errors become a tilt
    of the pads against the wall, and a tilt of more than about 3 degrees leaves one pad's
    far end off the wall (beyond the 1 mm membrane). Two things bias those normals on a
    vessel: noise (a smooth 6 cm wall affords 32 neighbours, which average more of it out)
    and the rounded lip, which pulls the normals of seeds within a centimetre or so of it
    upward. At 8-12 mm past the lip half the cup's contacts lay in that band; the default
    grasp depth, 14-18 mm past the lip, puts the pads where the wall is flat.
    """
    base = PlannerConfig()
    sampler = dataclasses.replace(base.sampler, max_approach_angle_deg=35.0)
    return dataclasses.replace(base, sampler=sampler, normal_neighbours=32)


def dishrack_planner(rack: DishRackConfig) -> PlannerConfig:
    """Planner settings for a dish rack: the approach limit follows how far its plates lean.

    A pad pair lies flat on a plate's faces only if the approach lies in the plate's plane,
    so on a plate leaning further than the approach limit no grasp is square. The default
    limit (20 degrees) was set on the default rack; a rack whose slots let a plate lean
    further (:func:`~pvp.sim.tableware.slot_max_lean`: wide slots, thin rims) widens it by as
    many degrees. A narrower rack keeps 20.
    """
    base = PlannerConfig()
    further = np.degrees(slot_max_lean(rack) - slot_max_lean(DishRackConfig()))
    if further <= 0.0:
        return base
    limit = min(base.sampler.max_approach_angle_deg + float(further), 90.0)
    sampler = dataclasses.replace(base.sampler, max_approach_angle_deg=limit)
    return dataclasses.replace(base, sampler=sampler)


def planner_for(scene: SceneConfig) -> PlannerConfig:
    """The planner settings a collection in ``scene`` uses unless told otherwise: a rack's
    follow its slots' lean (:func:`dishrack_planner`), a setting's its vessels' walls."""
    if task_named(scene.task).has_rack:
        return dishrack_planner(scene.rack)
    return table_planner()


def _balanced(candidates, points: np.ndarray, ids: np.ndarray, max_offset: float):
    """Keep grasps whose approach line passes near the middle of the object along the grasp.

    A plate held far from above its centre of mass hangs with a moment about the closing
    axis that only the pads' friction resists, so it swings in the hand during retrieval and
    the reversed trajectory no longer puts it back. The middle is that of the object's seen
    extent along each grasp's x axis, not the mean of its seen points: the rack and the
    plates in front hide a plate's lower part unevenly, which pulls the mean towards the side
    the camera sees best, while the widest chord, at the centre's height, still shows both
    edges. When no candidate is balanced, keep all.
    """
    if len(candidates) == 0:
        return candidates
    along_x = candidates.poses[:, :3, 0]  # the grasp x axis: along the rim
    tcp = np.einsum("kj,kj->k", candidates.poses[:, :3, 3], along_x)
    offset = np.empty(len(candidates))
    for object_id in np.unique(candidates.object_ids):
        rows = candidates.object_ids == object_id
        spans = along_x[rows] @ points[ids == object_id].T  # (k, n): each point along each x
        middle = 0.5 * (spans.min(axis=1) + spans.max(axis=1))
        offset[rows] = np.abs(middle - tcp[rows])
    keep = offset <= max_offset
    return candidates.subset(keep) if keep.any() else candidates


def plan_grasp(
    frame,
    objects: Sequence[SceneObject],
    query: str,
    rng: np.random.Generator,
    cfg: PlannerConfig | None = None,
) -> GraspPlan:
    """Plan one grasp on an object the query names.

    Args:
        frame: An :class:`~pvp.sim.sensors.RGBDFrame` (depth with noise, believed pose).
        objects: The scene's objects; their order must match ``frame.object_names``' ids.
        query: Text such as ``"plates"`` or ``"green plate"``.
        rng: Random generator (sampling and the random choice).
        cfg: Planner settings; defaults when None.

    Returns:
        The plan, with L (candidates sampled) and K (left after pruning) recorded.

    Raises:
        UnknownObjectError: The query matches nothing (the message lists the scene).
        NoGraspError: No candidate survives (e.g. the selected objects are hidden).
    """
    cfg = cfg or PlannerConfig()
    selected = select_objects(query, objects)
    names = tuple(frame.object_names)
    sel_ids = {names.index(o.name) for o in selected}
    movable = np.array([o.movable for o in objects], dtype=bool)
    h, w = frame.depth.shape
    intrinsics = CameraIntrinsics(w, h, frame.fovy_deg)
    depth = drop_depth_discontinuities(frame.depth, cfg.discontinuity_jump)
    points = depth_to_points(depth, intrinsics, frame.cam_to_world)  # (H*W, 3)
    seg = frame.segmentation.reshape(-1)
    keep = np.isfinite(points[:, 0]) & (points[:, 2] > cfg.min_height)
    pts, ids = points[keep], seg[keep]
    if not np.isin(ids, list(sel_ids)).any():
        raise NoGraspError(
            f"the scene camera does not see {query!r}; it holds: {describe_scene(objects)}"
        )
    # Seeds on the selected objects only, as Contact-GraspNet proposes grasps in the local
    # regions of a segmentation: a hard-to-see object then gets the whole sampling budget.
    # Everything else (other objects, the rack, the table) still counts for collisions.
    seed_mask = np.isin(ids, list(sel_ids)) & movable[np.maximum(ids, 0)]
    # Both contacts lie on the seed's object, so no other point's normal is ever read.
    normals = estimate_normals(
        pts, camera_position(frame.cam_to_world), cfg.normal_neighbours, where=seed_mask
    )
    candidates = sample_grasps(pts, normals, rng, cfg.sampler, ids, seed_mask)
    pruned = prune_to_masks(
        candidates, frame.segmentation, intrinsics, frame.cam_to_world, sel_ids, cfg.min_hits
    )
    pruned = _balanced(pruned, pts, ids, cfg.max_balance_offset)
    logger.info("grasp planning %r: L=%d, K=%d", query, len(candidates), len(pruned))
    index = choose_index(pruned, rng)
    grasp = pruned.poses[index].copy()
    return GraspPlan(
        grasp=grasp,
        pregrasp=pregrasp_of(grasp, cfg.sampler.pregrasp_offset),
        num_candidates=len(candidates),
        num_pruned=len(pruned),
        object_name=names[int(pruned.object_ids[index])],
        width=float(pruned.widths[index]),
        score=float(pruned.scores[index]),
    )
