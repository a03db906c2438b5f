"""A geometric antipodal grasp sampler: the stand-in for Contact-GraspNet.

Grasp pose = the Franka tool-centre-point (TCP) frame: +z is the approach direction (from the
hand into the object), +y the closing axis (the line between the finger pads), x = y cross z.
The TCP sits midway between the pads and halfway along their length.

Sampling, per seed point p with outward normal n (see :func:`sample_grasps`):

1. Look along -n for the exit surface: a point q within ``max_width`` of p, near the ray,
   whose normal makes the pair antipodal inside the friction cone. The closing axis is
   ``y = (p - q) / |p - q|`` and the contacts' midpoint c is the grasp centre.
2. Approach: the preferred direction (world -z) projected perpendicular to y, rotated about y
   by a random angle; rejected beyond ``max_approach_angle_deg``.
3. Depth: the object's outline is the first point of the object the open hand meets moving
   along +z (inside the hand's slab). The TCP goes ``grasp_depth`` past it, and the contacts
   must lie within the pads' length. Points of other objects, or of the same object outside
   the contacts, inside the open fingers' sweep reject the candidate (a collision).
4. Score from antipodality, approach alignment and width margin, each in [0, 1].
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.spatial import cKDTree

from pvp import se3
from pvp.errors import ConfigError, PvpError
from pvp.grasping.pointcloud import CameraIntrinsics, project_points

logger = logging.getLogger(__name__)


class NoGraspError(PvpError):
    """The planner found no grasp (none sampled, or none left after pruning)."""


@dataclass(frozen=True)
class GraspSamplerConfig:
    """Settings of the antipodal sampler.

    Attributes:
        num_candidates: L, how many candidates to return (at most).
        max_attempts: Seeds tried before giving up on reaching L.
        max_width: The hand's largest opening (m); contact width must be below it.
        min_width: Smallest contact width (m); rejects pairs on the same surface.
        width_clearance: Free space (m) the open hand needs beyond the object's width.
        friction_coef: Coulomb friction coefficient mu; the cone half-angle is atan(mu).
        contact_radius: How far (m) from the ray along -n an exit point may lie.
        pad_length: Finger pad length along the approach (m).
        pad_width: Finger pad width along TCP x (m).
        grasp_depth: (min, max) distance (m) the TCP sits past the object's outline along
            the approach; sampled uniformly per candidate.
        pregrasp_offset: Pregrasp distance (m) back along the approach axis.
        approach_direction: Preferred world approach direction (normalised on use).
        approach_spread_deg: Std dev of the random rotation of the approach about y.
        max_approach_angle_deg: Largest angle between approach and the preferred direction.
        preferred_x: World direction the TCP x axis should point along; of the two equal
            grasps (a 180 degree turn about z) the one closer to it is returned, which keeps
            the wrist from flipping between candidates.
        occluded_thickness: When no exit surface is seen (a single view of a thin object hides
            its back), assume this thickness (m) behind p. ``None`` requires a seen exit.
        collision_margin: Distance (m) around the contacts that is not a collision.
        finger_thickness: Finger body thickness (m) beyond each pad, checked for collisions.
        opening: How far the hand opens before closing: ``"max"`` (``max_width``) or
            ``"fit"`` (contact width + ``width_clearance``, for objects packed closely, e.g.
            plates in neighbouring rack slots). Collisions are checked for that opening.
        min_pad_fill: Least fraction of the pad area (a 4 x 4 grid) the object must cover
            between the contacts; rejects grasps on edges and steep stretches of a rim. The
            cloud must be dense enough for it (point spacing below pad size / 4, 5 mm).
        neighbourhood_radius: Each candidate only looks at the points within this distance
            (m) of its seed (a KD-tree query), which bounds the cost per candidate; it must
            cover the hand (fingers and the palm just behind them).
    """

    num_candidates: int = 200
    max_attempts: int = 4000
    max_width: float = 0.08
    min_width: float = 0.002
    width_clearance: float = 0.01
    friction_coef: float = 0.5
    contact_radius: float = 0.004
    pad_length: float = 0.02
    pad_width: float = 0.02
    grasp_depth: tuple[float, float] = (0.008, 0.012)
    pregrasp_offset: float = 0.10
    approach_direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    approach_spread_deg: float = 8.0
    max_approach_angle_deg: float = 20.0
    preferred_x: tuple[float, float, float] = (1.0, 0.0, 0.0)
    occluded_thickness: float | None = None
    collision_margin: float = 0.003
    finger_thickness: float = 0.008
    opening: Literal["max", "fit"] = "max"
    min_pad_fill: float = 0.75
    neighbourhood_radius: float = 0.12

    def __post_init__(self) -> None:
        positive = {
            "max_width": self.max_width,
            "friction_coef": self.friction_coef,
            "contact_radius": self.contact_radius,
            "pad_length": self.pad_length,
            "pad_width": self.pad_width,
            "pregrasp_offset": self.pregrasp_offset,
        }
        for name, value in positive.items():
            if not value > 0.0:
                raise ConfigError(f"{name} must be > 0, got {value}")
        if self.num_candidates < 1 or self.max_attempts < self.num_candidates:
            raise ConfigError(
                f"need 1 <= num_candidates <= max_attempts, got {self.num_candidates}, "
                f"{self.max_attempts}"
            )
        if not 0.0 <= self.min_width < self.max_width - self.width_clearance:
            raise ConfigError(
                f"need 0 <= min_width < max_width - width_clearance, got {self.min_width}, "
                f"{self.max_width}, {self.width_clearance}"
            )
        lo, hi = self.grasp_depth
        if not 0.0 <= lo <= hi:
            raise ConfigError(f"grasp_depth must be (min, max) with 0 <= min <= max, got {lo, hi}")
        if not (self.approach_spread_deg >= 0.0 and 0.0 < self.max_approach_angle_deg <= 90.0):
            raise ConfigError(
                "need approach_spread_deg >= 0 and 0 < max_approach_angle_deg <= 90, got "
                f"{self.approach_spread_deg}, {self.max_approach_angle_deg}"
            )
        for name in ("approach_direction", "preferred_x"):
            if np.linalg.norm(getattr(self, name)) < 1e-9:
                raise ConfigError(f"{name} must be a non-zero vector")
        thick = self.occluded_thickness
        if thick is not None and not self.min_width <= thick <= self.max_width:
            raise ConfigError(f"occluded_thickness must be in [min_width, max_width], got {thick}")
        if self.opening not in ("max", "fit"):
            raise ConfigError(f"opening must be 'max' or 'fit', got {self.opening!r}")
        if not 0.0 <= self.min_pad_fill <= 1.0:
            raise ConfigError(f"min_pad_fill must be in [0, 1], got {self.min_pad_fill}")
        if self.finger_thickness < 0.0:
            raise ConfigError(f"finger_thickness must be >= 0, got {self.finger_thickness}")
        if self.collision_margin < 0.0:
            raise ConfigError(f"collision_margin must be >= 0, got {self.collision_margin}")
        if not self.neighbourhood_radius >= self.max_width:
            raise ConfigError(
                f"neighbourhood_radius must be >= max_width ({self.max_width}), got "
                f"{self.neighbourhood_radius}"
            )


@dataclass(frozen=True)
class GraspCandidates:
    """A set of grasp candidates (L of them, or K after pruning).

    Attributes:
        poses: (L, 4, 4) TCP poses in the world.
        widths: (L,) distance between the two contacts (m).
        scores: (L,) quality in [0, 1], higher is better.
        contacts: (L, 2, 3) contact points in the world: the seed (+y finger) and the exit.
        object_ids: (L,) id of the object grasped (0 when ids were not given).
        openings: (L,) how far the hand must open before closing (m).
    """

    poses: np.ndarray
    widths: np.ndarray
    scores: np.ndarray
    contacts: np.ndarray
    object_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    openings: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        n = len(self.poses)
        shapes = {
            "poses": (self.poses.shape, (n, 4, 4)),
            "widths": (self.widths.shape, (n,)),
            "scores": (self.scores.shape, (n,)),
            "contacts": (self.contacts.shape, (n, 2, 3)),
            "object_ids": (self.object_ids.shape, (n,)),
            "openings": (self.openings.shape, (n,)),
        }
        for name, (got, want) in shapes.items():
            if got != want:
                raise ValueError(f"GraspCandidates.{name} has shape {got}, expected {want}")

    def __len__(self) -> int:
        return len(self.poses)

    @staticmethod
    def empty() -> GraspCandidates:
        """No candidates."""
        return GraspCandidates(
            np.zeros((0, 4, 4)),
            np.zeros(0),
            np.zeros(0),
            np.zeros((0, 2, 3)),
            np.zeros(0, dtype=np.int64),
            np.zeros(0),
        )

    def subset(self, keep: np.ndarray) -> GraspCandidates:
        """The candidates selected by a boolean mask or index array."""
        return GraspCandidates(
            self.poses[keep],
            self.widths[keep],
            self.scores[keep],
            self.contacts[keep],
            self.object_ids[keep],
            self.openings[keep],
        )


@dataclass(frozen=True)
class GraspPlan:
    """The planner's answer.

    Attributes:
        grasp: (4, 4) TCP pose to close the gripper at.
        pregrasp: (4, 4) TCP pose ``pregrasp_offset`` back along the approach axis.
        num_candidates: L, candidates sampled.
        num_pruned: K, candidates left after pruning to the selected masks.
        object_name: Name of the object the chosen grasp is on.
        width: Expected opening at contact (m).
        score: The chosen candidate's score.
    """

    grasp: np.ndarray
    pregrasp: np.ndarray
    num_candidates: int
    num_pruned: int
    object_name: str
    width: float = 0.0
    score: float = 0.0


def _unit(v: np.ndarray) -> np.ndarray:
    return np.asarray(v, dtype=np.float64) / np.linalg.norm(v)


def _rotate_about(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    return se3.rotvec_to_matrix(axis * angle) @ v


class _Sampler:
    """Per-call state: the cloud, its normals and ids, and the config."""

    def __init__(
        self,
        points: np.ndarray,
        normals: np.ndarray,
        ids: np.ndarray,
        cfg: GraspSamplerConfig,
    ) -> None:
        self.all_points = points
        self.all_normals = normals
        self.all_ids = ids
        self.points, self.normals, self.ids = points, normals, ids
        self.tree = cKDTree(points)
        self.cfg = cfg
        self.cos_cone = float(np.cos(np.arctan(cfg.friction_coef)))
        self.pref = _unit(np.asarray(cfg.approach_direction))
        self.pref_x = _unit(np.asarray(cfg.preferred_x))
        self.cos_max_approach = float(np.cos(np.deg2rad(cfg.max_approach_angle_deg)))
        # Every exit point lies within this distance of its seed (at most max_width -
        # width_clearance along -n and contact_radius off the ray): the first checks of a
        # candidate need only these points, the full neighbourhood only the survivors.
        self.exit_reach = float(np.hypot(cfg.max_width - cfg.width_clearance, cfg.contact_radius))

    def exit_point(self, i: int) -> tuple[np.ndarray, float] | None:
        """The antipodal exit point along -n from seed i and its normal's cosine, or None."""
        cfg = self.cfg
        p, n = self.points[i], self.normals[i]
        same = self.ids == self.ids[i]
        v = self.points[same] - p  # (M, 3)
        s = -(v @ n)  # distance along -n
        perp = np.linalg.norm(v + s[:, None] * n, axis=1)
        ok = (s >= cfg.min_width) & (s <= cfg.max_width - cfg.width_clearance)
        ok &= perp <= cfg.contact_radius
        if ok.any():
            cand = np.flatnonzero(ok)
            d = v[cand] / np.linalg.norm(v[cand], axis=1, keepdims=True)  # p -> q directions
            nq = self.normals[same][cand]
            anti = (-(d @ n) >= self.cos_cone) & (np.einsum("ij,ij->i", d, nq) >= self.cos_cone)
            if anti.any():
                k = np.argmin(np.where(anti, s[cand], np.inf))  # the first exit along the ray
                return self.points[same][cand[k]], float(d[k] @ nq[k])
        if cfg.occluded_thickness is not None:
            # Unseen exit: assume it, at the cone's edge so that seen pairs score higher.
            return p - cfg.occluded_thickness * n, self.cos_cone
        return None

    def pad_fill(self, rel: np.ndarray, tcp_z: float) -> float:
        """Fraction of a 4 x 4 grid over the pad (x by z) holding points of the object."""
        cfg = self.cfg
        gx = np.floor((rel[:, 0] / cfg.pad_width + 0.5) * 4).astype(np.int64)
        gz = np.floor(((rel[:, 2] - tcp_z) / cfg.pad_length + 0.5) * 4).astype(np.int64)
        ok = (gx >= 0) & (gx < 4) & (gz >= 0) & (gz < 4)
        return len(np.unique(gx[ok] * 4 + gz[ok])) / 16.0

    def _focus(self, seed: int, radius: float) -> None:
        """Restrict the working cloud to the points within ``radius`` of the seed (which
        becomes index 0)."""
        near = np.asarray(self.tree.query_ball_point(self.all_points[seed], radius), dtype=np.int64)
        near = np.concatenate([[seed], near[near != seed]])
        self.points = self.all_points[near]
        self.normals = self.all_normals[near]
        self.ids = self.all_ids[near]

    def candidate(self, i: int, rng: np.random.Generator) -> tuple | None:
        """One candidate from seed i, or None when it fails a check."""
        cfg = self.cfg
        if not np.isfinite(self.all_normals[i]).all():
            return None
        seed = i
        # First only the points an exit can be among (the exit point is then exactly the one
        # the full neighbourhood gives); most seeds fail before the full neighbourhood matters.
        self._focus(seed, self.exit_reach + 1e-6)
        i = 0
        p, n = self.points[i], self.normals[i]
        found = self.exit_point(i)
        if found is None:
            return None
        q, cos_q = found
        width = float(np.linalg.norm(p - q))
        y = (p - q) / width
        centre = 0.5 * (p + q)
        # Approach: the preferred direction made perpendicular to y, then spread about y.
        z0 = self.pref - (self.pref @ y) * y
        if np.linalg.norm(z0) < 1e-6:
            return None
        z0 = _unit(z0)
        spread = np.deg2rad(cfg.approach_spread_deg) * rng.standard_normal()
        z = _unit(_rotate_about(z0, y, spread))
        cos_app = float(z @ self.pref)
        if cos_app < self.cos_max_approach:
            return None
        x = np.cross(y, z)
        basis = np.stack([x, y, z], axis=1)
        opening = cfg.max_width if cfg.opening == "max" else width + cfg.width_clearance
        half = min(opening, cfg.max_width) / 2 + cfg.finger_thickness
        # The outline among these points can only lie lower than the true one (a subset of
        # the object): if the TCP would already sit too far past it, the seed is out. (The
        # depth is drawn exactly when the full check would draw it: when the object is seen
        # in the slab.)
        rel = (self.points - centre) @ basis
        slab = (np.abs(rel[:, 0]) <= cfg.pad_width / 2) & (np.abs(rel[:, 1]) <= half)
        own = slab & (self.ids == self.ids[i])
        depth = None
        if own.any():
            depth = rng.uniform(*cfg.grasp_depth)
            if float(rel[own, 2].min()) + depth < -cfg.pad_length / 2:
                return None
        # Only the seed's neighbourhood matters for the rest (index 0 is the seed itself).
        self._focus(seed, cfg.neighbourhood_radius)
        # Hand-frame coordinates of the cloud around the centre.
        rel = (self.points - centre) @ basis  # (N, 3)
        slab = (np.abs(rel[:, 0]) <= cfg.pad_width / 2) & (np.abs(rel[:, 1]) <= half)
        same = self.ids == self.ids[i]
        own = slab & same
        if not own.any():
            return None
        outline = float(rel[own, 2].min())  # first point of the object met along +z
        if depth is None:
            depth = rng.uniform(*cfg.grasp_depth)
        tcp_z = outline + depth
        if abs(tcp_z) > cfg.pad_length / 2:  # contacts (at z = 0) must touch the pads
            return None
        reach = tcp_z + cfg.pad_length / 2  # fingertips' depth in the hand frame
        between = np.abs(rel[:, 1]) <= width / 2 + cfg.collision_margin
        fill = self.pad_fill(rel[own & between], tcp_z)
        if fill < cfg.min_pad_fill:  # e.g. a steep stretch of a rim, or an edge
            return None
        swept = slab & (rel[:, 2] <= reach)
        if (swept & ~same).any() or (swept & same & ~between).any():
            return None
        if x @ self.pref_x < -1e-9 or (abs(x @ self.pref_x) <= 1e-9 and y[1] > 0.0):
            x, y = -x, -y  # the same grasp turned 180 degrees about z
        pose = se3.make_pose(centre + tcp_z * z, np.stack([x, y, z], axis=1))
        anti = min(float(y @ n), cos_q)  # y = (p - q)/|p - q|, so y.n = -(d.n) for d = p->q
        anti_q = (anti - self.cos_cone) / (1.0 - self.cos_cone)
        app_q = (cos_app - self.cos_max_approach) / (1.0 - self.cos_max_approach)
        width_q = 1.0 - width / cfg.max_width
        score = 0.4 * anti_q + 0.25 * app_q + 0.15 * width_q + 0.2 * fill
        score = float(np.clip(score, 0.0, 1.0))
        contacts = np.stack([p, q]) if pose[:3, 1] @ (p - q) > 0 else np.stack([q, p])
        return pose, width, score, contacts, int(self.ids[i]), min(opening, cfg.max_width)


def _near_outline(
    points: np.ndarray, ids: np.ndarray, seeds: np.ndarray, cfg: GraspSamplerConfig
) -> np.ndarray:
    """The seeds close enough below their object's outline (seen along the preferred
    approach) for the pads to reach them; the others can never pass the depth check."""
    pref = _unit(np.asarray(cfg.approach_direction))
    height = -(points @ pref)  # larger = met earlier by an approaching hand
    basis = np.linalg.svd(np.eye(3) - np.outer(pref, pref))[0][:, :2]
    cell = np.floor((points @ basis) / (cfg.pad_width / 2)).astype(np.int64)
    keys = np.stack([ids, cell[:, 0], cell[:, 1]], axis=1)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    top = np.full(inverse.max() + 1, -np.inf)
    np.maximum.at(top, inverse, height)
    slack = 0.02 + cfg.max_width * np.sin(np.deg2rad(cfg.max_approach_angle_deg))
    reach = cfg.grasp_depth[1] + cfg.pad_length / 2 + slack
    return seeds[(top[inverse] - height)[seeds] <= reach]


def sample_grasps(
    points: np.ndarray,
    normals: np.ndarray,
    rng: np.random.Generator,
    cfg: GraspSamplerConfig | None = None,
    object_ids_per_point: np.ndarray | None = None,
    seed_mask: np.ndarray | None = None,
) -> GraspCandidates:
    """Sample up to L antipodal grasp candidates on a point cloud.

    Args:
        points: (N, 3) world points (finite).
        normals: (N, 3) outward unit normals (e.g. :func:`estimate_normals` facing the camera).
        rng: Random generator (seeds, approach spread, depth).
        cfg: Sampler settings; defaults when None.
        object_ids_per_point: (N,) int object id per point. With it, both contacts must lie on
            the same object and other objects' points in the hand's sweep are collisions.
            Without it the whole cloud is one object.
        seed_mask: (N,) bool, points allowed as seeds (e.g. movable objects only); every
            point still counts for collisions.

    Returns:
        Up to ``cfg.num_candidates`` candidates, sorted by descending score.
    """
    cfg = cfg or GraspSamplerConfig()
    pts = np.asarray(points, dtype=np.float64)
    nrm = np.asarray(normals, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or nrm.shape != pts.shape:
        raise ConfigError(f"points and normals must both be (N, 3), got {pts.shape}, {nrm.shape}")
    ids = (
        np.zeros(len(pts), dtype=np.int64)
        if object_ids_per_point is None
        else np.asarray(object_ids_per_point, dtype=np.int64)
    )
    if ids.shape != (len(pts),):
        raise ConfigError(f"object_ids_per_point must be ({len(pts)},), got {ids.shape}")
    seeds = np.arange(len(pts)) if seed_mask is None else np.flatnonzero(seed_mask)
    if len(seeds) == 0:
        return GraspCandidates.empty()
    near = _near_outline(pts, ids, seeds, cfg)
    seeds = near if len(near) else seeds
    # A necessary condition: the closing axis lies within the friction cone of the seed's
    # normal and within max_approach_angle of perpendicular to the preferred approach, so a
    # normal steeper than both angles together (e.g. the top of a rim seen from above) can
    # never give a candidate.
    pref = _unit(np.asarray(cfg.approach_direction))
    limit = np.arctan(cfg.friction_coef) + np.deg2rad(cfg.max_approach_angle_deg)
    if limit < np.pi / 2:
        steep = np.abs(nrm[seeds] @ pref) > np.sin(limit) + 1e-9
        seeds = seeds[~steep] if (~steep).any() else seeds
    sampler = _Sampler(pts, nrm, ids, cfg)
    found = []
    order = rng.choice(seeds, size=cfg.max_attempts, replace=len(seeds) < cfg.max_attempts)
    tried = 0
    for i in order:
        tried += 1
        cand = sampler.candidate(int(i), rng)
        if cand is not None:
            found.append(cand)
            if len(found) == cfg.num_candidates:
                break
    logger.debug("antipodal sampler: %d candidates from %d seeds", len(found), tried)
    if not found:
        return GraspCandidates.empty()
    poses, widths, scores, contacts, oids, openings = zip(*found, strict=True)
    order_by_score = np.argsort(-np.asarray(scores), kind="stable")
    return GraspCandidates(
        np.asarray(poses)[order_by_score],
        np.asarray(widths)[order_by_score],
        np.asarray(scores)[order_by_score],
        np.asarray(contacts)[order_by_score],
        np.asarray(oids, dtype=np.int64)[order_by_score],
        np.asarray(openings, dtype=np.float64)[order_by_score],
    )


def prune_to_masks(
    candidates: GraspCandidates,
    seg: np.ndarray,
    intrinsics: CameraIntrinsics,
    cam_to_world: np.ndarray,
    selected_ids: set[int] | list[int] | tuple[int, ...],
    min_hits: int = 2,
) -> GraspCandidates:
    """Keep the candidates that lie on the selected objects' masks (K <= L).

    Each candidate's two contacts and its TCP are projected into the segmentation image; a
    point "hits" when it lands inside the image on a pixel of a selected object.

    Args:
        candidates: The L sampled candidates.
        seg: (H, W) int object ids, -1 for background.
        intrinsics: Intrinsics of the camera that produced ``seg``.
        cam_to_world: (4, 4) pose of that camera.
        selected_ids: Ids of the objects the query selected.
        min_hits: How many of the 3 projected points must hit (1-3).

    Returns:
        The K surviving candidates, in their original order.
    """
    if not 1 <= min_hits <= 3:
        raise ConfigError(f"min_hits must be 1, 2 or 3, got {min_hits}")
    if len(candidates) == 0:
        return candidates
    seg = np.asarray(seg)
    selected = np.isin(seg, np.asarray(sorted(selected_ids), dtype=seg.dtype))
    pts = np.concatenate([candidates.contacts, candidates.poses[:, None, :3, 3]], axis=1)
    u, v, d = project_points(pts.reshape(-1, 3), intrinsics, cam_to_world)
    col = np.rint(np.nan_to_num(u, nan=-1.0)).astype(np.int64)
    row = np.rint(np.nan_to_num(v, nan=-1.0)).astype(np.int64)
    inside = (d > 0) & (col >= 0) & (col < seg.shape[1]) & (row >= 0) & (row < seg.shape[0])
    hit = np.zeros(len(col), dtype=bool)
    hit[inside] = selected[row[inside], col[inside]]
    keep = hit.reshape(-1, 3).sum(axis=1) >= min_hits
    logger.debug("pruned %d -> %d candidates", len(candidates), int(keep.sum()))
    return candidates.subset(keep)


def pregrasp_of(grasp: np.ndarray, offset: float) -> np.ndarray:
    """The pose ``offset`` metres back along the grasp's approach (+z) axis."""
    pre = np.array(grasp, dtype=np.float64, copy=True)
    pre[:3, 3] -= offset * pre[:3, 2]
    return pre


def choose_grasp(
    pruned: GraspCandidates,
    rng: np.random.Generator,
    cfg: GraspSamplerConfig | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Pick one pruned candidate uniformly at random, as the paper does.

    Args:
        pruned: The K candidates left after :func:`prune_to_masks`.
        rng: Random generator.
        cfg: Gives ``pregrasp_offset``; defaults when None.

    Returns:
        ``(grasp_pose, pregrasp_pose)``, each (4, 4).

    Raises:
        NoGraspError: ``pruned`` is empty.
    """
    index = choose_index(pruned, rng)
    cfg = cfg or GraspSamplerConfig()
    grasp = pruned.poses[index].copy()
    return grasp, pregrasp_of(grasp, cfg.pregrasp_offset)


def choose_index(pruned: GraspCandidates, rng: np.random.Generator) -> int:
    """Index of a uniformly random candidate; raises NoGraspError when there is none."""
    if len(pruned) == 0:
        raise NoGraspError(
            "no grasp candidate lies on the selected objects; check the query, the camera "
            "view, or raise GraspSamplerConfig.num_candidates"
        )
    return int(rng.integers(len(pruned)))
