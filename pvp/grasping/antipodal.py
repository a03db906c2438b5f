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

import itertools
import logging
from dataclasses import dataclass, field, fields
from typing import Literal

import numpy as np
from scipy.spatial import cKDTree

from pvp import se3
from pvp.errors import ArrayError, ConfigError, PvpError
from pvp.grasping import hand_sweep
from pvp.grasping.pointcloud import CameraIntrinsics, project_points
from pvp.sim.panda import HandBox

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
            the approach; sampled uniformly per candidate. 14-18 mm puts a 20 mm pad wholly
            on the object, its palm-side end 4-8 mm in from the outline, so a hand that
            settles a few millimetres out still touches with every row.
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
        finger_thickness: Fingertip thickness (m) beyond each pad, checked for collisions
            along the whole column behind the pads.
        hand_boxes: The hand's other parts (finger bodies, housing) as boxes in the TCP
            frame, checked for collisions with every point; none by default.
        opening: How far the hand opens before closing: ``"max"`` (``max_width``) or
            ``"fit"`` (contact width + ``width_clearance``, for objects packed closely, e.g.
            plates in neighbouring rack slots). Collisions are checked for that opening.
        min_pad_fill: Least fraction of the pad area (a 4 x 4 grid) the object must cover
            between the contacts; rejects grasps on edges and steep stretches of a rim. The
            cloud must be dense enough for it (point spacing below pad size / 4, 5 mm).
        neighbourhood_radius: Each candidate only looks at the points within this distance
            (m) of its seed (a KD-tree query), which bounds the cost per candidate; it must
            cover the hand (fingers and the palm just behind them).
        shallowest_depth: When only other objects are in the hand's way at the sampled depth,
            it tries shallower ones (2 mm apart) down to this distance (m) past the outline
            and keeps the deepest that clears: beside a taller neighbour the housing sits on
            its rim at the default depth. ``None``: the sampled depth only.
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
    grasp_depth: tuple[float, float] = (0.014, 0.018)
    pregrasp_offset: float = 0.10
    approach_direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    approach_spread_deg: float = 8.0
    max_approach_angle_deg: float = 20.0
    preferred_x: tuple[float, float, float] = (1.0, 0.0, 0.0)
    occluded_thickness: float | None = None
    collision_margin: float = 0.003
    finger_thickness: float = 0.008
    hand_boxes: tuple[HandBox, ...] = ()
    opening: Literal["max", "fit"] = "max"
    min_pad_fill: float = 0.75
    neighbourhood_radius: float = 0.12
    shallowest_depth: float | None = None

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
        shallowest = self.shallowest_depth
        if shallowest is not None and not 0.0 <= shallowest <= self.grasp_depth[1]:
            raise ConfigError(
                f"shallowest_depth must be in [0, grasp_depth's max {hi}], got {shallowest}"
            )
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
                raise ArrayError(f"GraspCandidates.{name} has shape {got}, expected {want}")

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


_DEPTH_STEP = 0.002  # m between the shallower depths a grasp that collides tries
_BATCH = 256  # seeds per first-stage batch: large enough to amortise, small enough to stop early
_FINISH_BATCH = 32  # first-stage survivors finished at once, for the same reason


def _unit(v: np.ndarray) -> np.ndarray:
    return np.asarray(v, dtype=np.float64) / np.linalg.norm(v)


def _rows_dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products of two (N, 3) arrays."""
    return np.einsum("ij,ij->i", a, b)


@dataclass(frozen=True)
class _Early:
    """What the first stage found for the seeds that passed it (one row per seed)."""

    seeds: np.ndarray  # (S,) point indices
    exits: np.ndarray  # (S, 3) exit points q
    cos_exit: np.ndarray  # (S,) cosine between the closing line and q's normal
    y: np.ndarray  # (S, 3) closing axis
    z: np.ndarray  # (S, 3) approach
    cos_app: np.ndarray  # (S,) cosine between approach and the preferred direction
    depths: np.ndarray  # (S,) TCP distance past the outline

    def rows(self, start: int, count: int) -> _Early:
        """Seeds ``start`` to ``start + count`` (fewer at the end)."""
        sl = slice(start, start + count)
        return _Early(*(getattr(self, f.name)[sl] for f in fields(self)))


class _Sampler:
    """Per-call state: the cloud, its normals and ids, and the config.

    A candidate is checked in two stages. The first (:meth:`first_stage`) runs on a batch of
    seeds at once and looks at few points: the exit point, the closing axis, the approach and
    its angle, and a bound of the depth check. On a packed rack more than nine seeds in ten
    fail it. The survivors go through :meth:`finish` a few dozen at a time, which looks at the
    whole neighbourhood the hand can touch.
    """

    def __init__(
        self,
        points: np.ndarray,
        normals: np.ndarray,
        ids: np.ndarray,
        cfg: GraspSamplerConfig,
        exhaustive: bool = False,
    ) -> None:
        """Index the cloud.

        Args:
            exhaustive: Look for exits in one ball of the whole reach and skip the depth
                bound: the slow reference the tests hold the two shortcuts to.
        """
        self.points, self.normals, self.ids = points, normals, ids
        self.tree = cKDTree(points)
        self.cfg = cfg
        self.cos_cone = float(np.cos(np.arctan(cfg.friction_coef)))
        self.pref = _unit(np.asarray(cfg.approach_direction))
        self.pref_x = _unit(np.asarray(cfg.preferred_x))
        self.cos_max_approach = float(np.cos(np.deg2rad(cfg.max_approach_angle_deg)))
        longest = cfg.max_width - cfg.width_clearance
        # Balls along -n covering every point within contact_radius of the ray between
        # min_width and the longest width: centres ``step`` apart, radius to a gap's corner.
        step = 2.0 * cfg.contact_radius
        self._ray_steps = np.linspace(
            cfg.min_width, longest, max(2, int(np.ceil((longest - cfg.min_width) / step)) + 1)
        )
        gap = self._ray_steps[1] - self._ray_steps[0]
        self._ray_radius = float(np.hypot(gap / 2, cfg.contact_radius)) + 1e-6
        self._depth_probe = 0.02  # radius (m) of the ball the depth bound looks in
        shallowest = np.nan if cfg.shallowest_depth is None else cfg.shallowest_depth
        self._geometry = np.zeros(7)
        self._geometry[hand_sweep.PAD_WIDTH] = cfg.pad_width
        self._geometry[hand_sweep.PAD_LENGTH] = cfg.pad_length
        self._geometry[hand_sweep.FINGER_THICKNESS] = cfg.finger_thickness
        self._geometry[hand_sweep.COLLISION_MARGIN] = cfg.collision_margin
        self._geometry[hand_sweep.MIN_PAD_FILL] = cfg.min_pad_fill
        self._geometry[hand_sweep.SHALLOWEST_DEPTH] = shallowest
        self._geometry[hand_sweep.DEPTH_STEP] = _DEPTH_STEP
        self._boxes = hand_sweep.box_table(cfg.hand_boxes)
        if exhaustive:
            self._ray_steps = np.zeros(1)
            self._ray_radius = float(np.hypot(longest, cfg.contact_radius)) + 1e-6
            self._depth_probe = 0.0

    def _pairs(self, centres: np.ndarray, radius: float | None = None):
        """(point, seed row) pairs: the points within ``radius`` of any of a seed's centres.

        Args:
            centres: (B, J, 3) J ball centres per seed.
            radius: Ball radius (default: the ray balls').
        """
        b, j = centres.shape[:2]
        r = self._ray_radius if radius is None else radius
        balls = self.tree.query_ball_point(centres.reshape(-1, 3), r)
        counts = np.fromiter((len(x) for x in balls), dtype=np.int64, count=len(balls))
        near = np.fromiter(itertools.chain.from_iterable(balls), dtype=np.int64, count=counts.sum())
        row = np.repeat(np.arange(b * j) // j, counts)
        return near, row

    def _opening(self, width: np.ndarray) -> np.ndarray:
        """How far the hand opens for each contact width (never beyond its largest opening)."""
        cfg = self.cfg
        if cfg.opening == "max":
            return np.full_like(width, cfg.max_width)
        return np.minimum(width + cfg.width_clearance, cfg.max_width)

    def first_stage(self, seeds: np.ndarray, spreads: np.ndarray, depths: np.ndarray) -> _Early:
        """The checks that need only each seed's exit neighbourhood, for a batch of seeds.

        Args:
            seeds: (B,) point indices.
            spreads: (B,) standard-normal draws that turn each approach about its closing axis.
            depths: (B,) TCP distance past the outline, one per seed.
        """
        finite = np.isfinite(self.normals[seeds]).all(axis=1)
        seeds, spreads, depths = seeds[finite], spreads[finite], depths[finite]
        exits, cos_exit, unseen = self._exits(seeds)
        width, y, z, cos_app, alive = self._approaches(seeds, exits, spreads, unseen)
        if self._depth_probe > 0.0:  # the exhaustive reference skips the bound
            alive &= self._within_depth_bound(seeds, exits, width, y, z, depths, alive)
        a = alive
        return _Early(seeds[a], exits[a], cos_exit[a], y[a], z[a], cos_app[a], depths[a])

    def _exits(self, seeds: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Step 1, the exit: the nearest point along -n, near the ray, antipodal with the seed.

        Returns:
            ``(exits, cos_exit, unseen)``: (S, 3) exit points (NaN where none), (S,) cosine
            between the closing line and the exit's normal, (S,) bool: no exit found.
        """
        cfg = self.cfg
        p, n = self.points[seeds], self.normals[seeds]
        # Candidate exits lie in a thin cylinder along -n: cover it with small balls strung
        # along the ray, far fewer points than one ball of the whole reach.
        near, row = self._pairs(p[:, None, :] - self._ray_steps[None, :, None] * n[:, None, :])
        same = self.ids[near] == self.ids[seeds][row]
        near, row = near[same], row[same]
        v = self.points[near] - p[row]
        s = -_rows_dot(v, n[row])  # distance along -n
        perp = np.linalg.norm(v + s[:, None] * n[row], axis=1)
        ok = (s >= cfg.min_width) & (s <= cfg.max_width - cfg.width_clearance)
        ok &= perp <= cfg.contact_radius
        dist = np.linalg.norm(v, axis=1)
        d = v / np.where(dist > 0.0, dist, 1.0)[:, None]  # p -> q directions
        cos_q = _rows_dot(d, self.normals[near])
        ok &= (-_rows_dot(d, n[row]) >= self.cos_cone) & (cos_q >= self.cos_cone)
        exits = np.full_like(p, np.nan)
        cos_exit = np.full(len(seeds), np.nan)
        valid = np.flatnonzero(ok)
        order = valid[np.lexsort((s[valid], row[valid]))]  # by seed, then along the ray
        first = order[np.r_[True, row[order][1:] != row[order][:-1]]] if len(order) else order
        exits[row[first]] = self.points[near[first]]
        cos_exit[row[first]] = cos_q[first]
        unseen = np.isnan(cos_exit)
        if cfg.occluded_thickness is not None:
            # Unseen exit: assume it, at the cone's edge so that seen pairs score higher.
            exits[unseen] = p[unseen] - cfg.occluded_thickness * n[unseen]
            cos_exit[unseen] = self.cos_cone
            unseen[:] = False
        return exits, cos_exit, unseen

    def _approaches(
        self, seeds: np.ndarray, exits: np.ndarray, spreads: np.ndarray, unseen: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step 2, the approach: the preferred direction made perpendicular to y, spread about y.

        Returns:
            ``(width, y, z, cos_app, alive)``: contact width, closing axis, approach, its
            cosine with the preferred direction, and which seeds are still candidates.
        """
        p = self.points[seeds]
        with np.errstate(invalid="ignore", divide="ignore"):  # rows without an exit are NaN
            width = np.linalg.norm(p - exits, axis=1)
            y = (p - exits) / width[:, None]
            z0 = self.pref - (y @ self.pref)[:, None] * y
            z0_norm = np.linalg.norm(z0, axis=1)
            z0 = z0 / z0_norm[:, None]
            angle = np.deg2rad(self.cfg.approach_spread_deg) * spreads
            # z0 is perpendicular to y, so turning it about y is a rotation in their plane.
            z = z0 * np.cos(angle)[:, None] + np.cross(y, z0) * np.sin(angle)[:, None]
            z /= np.linalg.norm(z, axis=1, keepdims=True)
            cos_app = z @ self.pref
            alive = ~unseen & (z0_norm >= 1e-6) & (cos_app >= self.cos_max_approach)
        return width, y, z, cos_app, alive

    def _within_depth_bound(
        self,
        seeds: np.ndarray,
        exits: np.ndarray,
        width: np.ndarray,
        y: np.ndarray,
        z: np.ndarray,
        depths: np.ndarray,
        alive: np.ndarray,
    ) -> np.ndarray:
        """Step 3, depth, bounded: False for the live seeds whose contacts the TCP cannot reach.

        A point of the object in the hand's slab more than ``pad_length / 2 + depth`` before
        the contacts along +z means the TCP cannot reach them. Looking only near the first
        point where that is so can miss such points (:meth:`finish` then rejects the seed),
        never invent one.
        """
        cfg = self.cfg
        reachable = np.ones(len(seeds), dtype=bool)
        centre = 0.5 * (self.points[seeds] + exits)
        limit = cfg.pad_length / 2 + depths
        live = np.flatnonzero(alive)
        watch = centre[live] - (limit[live] + self._depth_probe)[:, None] * z[live]
        near, row = self._pairs(watch[:, None, :], self._depth_probe)
        row = live[row]
        keep = self.ids[near] == self.ids[seeds][row]
        near, row = near[keep], row[keep]
        rel = self.points[near] - centre[row]
        half = self._opening(width) / 2 + cfg.finger_thickness
        slab = np.abs(_rows_dot(rel, np.cross(y[row], z[row]))) <= cfg.pad_width / 2
        slab &= np.abs(_rows_dot(rel, y[row])) <= half[row]
        too_high = slab & (_rows_dot(rel, z[row]) < -limit[row])
        reachable[row[too_high]] = False
        return reachable

    def finish(self, early: _Early) -> list[tuple | None]:
        """The rest of the checks for each survivor of the first stage: a candidate or None.

        Each survivor looks at the points near its seed (the hand's fingers and the palm
        behind them) in its hand frame; the compiled depth search (:mod:`hand_sweep`) then
        finds where along the approach the hand can stop.
        """
        cfg = self.cfg
        if len(early.seeds) == 0:
            return []
        p, q = self.points[early.seeds], early.exits
        centres = 0.5 * (p + q)
        xs = np.cross(early.y, early.z)
        # One norm per row, as a single vector's is taken: a norm along an axis sums
        # differently and may differ in the last bit.
        widths = np.array([float(np.linalg.norm(d)) for d in p - q])
        openings = self._opening(widths)
        # Sorted, as a single point's query is: each neighbourhood's rows in the same order.
        balls = self.tree.query_ball_point(p, cfg.neighbourhood_radius, return_sorted=True)
        rels, nears = [], []
        for k, ball in enumerate(balls):
            near = np.asarray(ball, dtype=np.int64)
            basis = np.stack([xs[k], early.y[k], early.z[k]], axis=1)
            rels.append((self.points[near] - centres[k]) @ basis)  # hand-frame coordinates
            nears.append(near)
        counts = np.array([len(n) for n in nears])
        near = np.concatenate(nears)
        same = self.ids[near] == np.repeat(self.ids[early.seeds], counts)
        offsets = np.concatenate([[0], np.cumsum(counts)])
        found, tcp_z, fill = hand_sweep.clear_depths(
            np.concatenate(rels), same, offsets, widths, openings, early.depths,
            self._geometry, self._boxes,
        )  # fmt: skip
        return [
            self._candidate(early, k, xs[k], widths[k], openings[k], tcp_z[k], fill[k])
            if found[k]
            else None
            for k in range(len(found))
        ]

    def _candidate(
        self,
        early: _Early,
        k: int,
        x: np.ndarray,
        width: float,
        opening: float,
        tcp_z: float,
        fill: float,
    ) -> tuple:
        """Survivor k as a candidate: its TCP pose, width, score, contacts, object, opening."""
        cfg = self.cfg
        seed = int(early.seeds[k])
        p, n, q = self.points[seed], self.normals[seed], early.exits[k]
        y, z, cos_app = early.y[k], early.z[k], float(early.cos_app[k])
        centre = 0.5 * (p + q)
        # y = (p - q)/|p - q|, so y.n is the cosine at the seed (before any turn).
        anti = min(float(y @ n), float(early.cos_exit[k]))
        if x @ self.pref_x < -1e-9 or (abs(x @ self.pref_x) <= 1e-9 and y[1] > 0.0):
            x, y = -x, -y  # the same grasp turned 180 degrees about z
        pose = se3.make_pose(centre + float(tcp_z) * z, np.stack([x, y, z], axis=1))
        anti_q = (anti - self.cos_cone) / (1.0 - self.cos_cone)
        app_q = (cos_app - self.cos_max_approach) / (1.0 - self.cos_max_approach)
        width_q = 1.0 - width / cfg.max_width
        score = 0.4 * anti_q + 0.25 * app_q + 0.15 * width_q + 0.2 * float(fill)
        score = float(np.clip(score, 0.0, 1.0))
        contacts = np.stack([p, q]) if pose[:3, 1] @ (p - q) > 0 else np.stack([q, p])
        return pose, float(width), score, contacts, int(self.ids[seed]), float(opening)


def _near_outline(
    points: np.ndarray, ids: np.ndarray, seeds: np.ndarray, cfg: GraspSamplerConfig
) -> np.ndarray:
    """The seeds close enough below their object's outline (seen along the preferred
    approach) for the pads to reach them; the others can never pass the depth check."""
    pref = _unit(np.asarray(cfg.approach_direction))
    height = -(points @ pref)  # larger = met earlier by an approaching hand
    basis = np.linalg.svd(np.eye(3) - np.outer(pref, pref))[0][:, :2]
    cell = np.floor((points @ basis) / (cfg.pad_width / 2)).astype(np.int64)
    _, inverse = np.unique(_cell_keys(ids, cell), return_inverse=True)
    inverse = inverse.reshape(-1)
    top = np.full(inverse.max() + 1, -np.inf)
    np.maximum.at(top, inverse, height)
    slack = 0.02 + cfg.max_width * np.sin(np.deg2rad(cfg.max_approach_angle_deg))
    reach = cfg.grasp_depth[1] + cfg.pad_length / 2 + slack
    return seeds[(top[inverse] - height)[seeds] <= reach]


def _cell_keys(ids: np.ndarray, cell: np.ndarray) -> np.ndarray:
    """One int64 per (object id, cell column, cell row), equal exactly when all three are:
    a 1-D key sorts far faster than ``np.unique(..., axis=0)`` over the triples."""
    cols = [ids.astype(np.int64), cell[:, 0], cell[:, 1]]
    key = np.zeros(len(ids), dtype=np.int64)
    for col in cols:
        low = col.min() if len(col) else 0
        span = (col.max() - low + 1) if len(col) else 1
        key = key * span + (col - low)
    return key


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
    pts, nrm, ids = _checked_cloud(points, normals, object_ids_per_point)
    seeds = _promising_seeds(pts, nrm, ids, seed_mask, cfg)
    if len(seeds) == 0:
        return GraspCandidates.empty()
    attempts = cfg.max_attempts
    order = rng.choice(seeds, size=attempts, replace=len(seeds) < attempts)
    spreads = rng.standard_normal(attempts)  # one approach spread and one depth per attempt
    depths = rng.uniform(*cfg.grasp_depth, size=attempts)
    found = _search(_Sampler(pts, nrm, ids, cfg), order, spreads, depths)
    return _by_score(found)


def _checked_cloud(
    points: np.ndarray, normals: np.ndarray, object_ids_per_point: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points, normals and object ids as float64 / int64 arrays of matching lengths."""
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
    return pts, nrm, ids


def _promising_seeds(
    pts: np.ndarray,
    nrm: np.ndarray,
    ids: np.ndarray,
    seed_mask: np.ndarray | None,
    cfg: GraspSamplerConfig,
) -> np.ndarray:
    """The seed points worth trying: allowed, near their object's outline, not too steep.

    A filter that would leave no seed at all is skipped, so that the sampler still tries.
    """
    seeds = np.arange(len(pts)) if seed_mask is None else np.flatnonzero(seed_mask)
    if len(seeds) == 0:
        return seeds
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
    return seeds


def _search(
    sampler: _Sampler, order: np.ndarray, spreads: np.ndarray, depths: np.ndarray
) -> list[tuple]:
    """Check the drawn attempts batch by batch until L candidates are found or none are left."""
    wanted = sampler.cfg.num_candidates
    attempts = len(order)
    found: list[tuple] = []
    tried = 0
    while tried < attempts and len(found) < wanted:
        batch = slice(tried, tried + _BATCH)
        early = sampler.first_stage(order[batch], spreads[batch], depths[batch])
        tried = min(attempts, tried + _BATCH)
        for rows in range(0, len(early.seeds), _FINISH_BATCH):
            kept = [c for c in sampler.finish(early.rows(rows, _FINISH_BATCH)) if c is not None]
            found.extend(kept[: wanted - len(found)])
            if len(found) == wanted:
                break
    logger.debug("antipodal sampler: %d candidates from %d seeds", len(found), tried)
    return found


def _by_score(found: list[tuple]) -> GraspCandidates:
    """The candidates :meth:`_Sampler.finish` returned, sorted by descending score."""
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
    return grasp, se3.pregrasp_of(grasp, cfg.pregrasp_offset)


def choose_index(pruned: GraspCandidates, rng: np.random.Generator) -> int:
    """Index of a uniformly random candidate; raises NoGraspError when there is none."""
    if len(pruned) == 0:
        raise NoGraspError(
            "no grasp candidate lies on the selected objects; check the query, the camera "
            "view, or raise GraspSamplerConfig.num_candidates"
        )
    return int(rng.integers(len(pruned)))
