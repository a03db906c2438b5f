"""Tactile images -> contact region -> tactile regrasp (TR) decision and correction.

A tactile image is a (rows, cols) float array of contact intensity per finger pad
(penetration depth in metres, >= 0). Row 0 is the pad's fingertip end; the row index grows
*against* the approach direction (fingertip -> palm). Columns run along TCP +x, for both pads.
Pad coordinates (metres, origin at the pad centre): ``x`` along TCP +x, ``z`` along TCP +z
(approach), so row r sits at ``z = ((rows - 1) / 2 - r) * pitch``.

Active taxels are counted, not summed: the depth reading depends on force and contact softness,
the count on how much of the pad the object covers. A shallow grasp covers only the first rows
at the fingertip; pushing the TCP deeper along +z by the missing rows times the pitch covers
the ideal region.

A grasp whose closing axis is tilted against the object's faces reads partial contact too, but
at opposite ends of the two pads: the slab between parallel pads touches the left pad (TCP +y)
where its face leans out furthest and the right pad where the other face does. A tilt by an
angle a about TCP z puts the left patch at +x and the right one at -x; a tilt about TCP x by
b puts the left patch towards the palm (-z) and the right one at the fingertip. Turning the
hand about the axis ``(-dz, 0, dx)`` (dx, dz: left centroid minus right centroid) lines the
pads up with the faces. With both pads ``w`` apart and the patches ``D`` apart along them, the
tilt is at most about ``atan(D / w)``; the regrasp turns by half that (part of the offset
comes from the rim's curve, not the tilt, so the full angle would overshoot), at most
``max_rotation_step_deg`` at a time.

Where both pads press on a face, the depths say more than where the patches lie: a face
tilted against a pad by an angle ``a`` sinks into it deeper on one side, the depth growing by
``tan(a)`` per metre across the patch. A plane fitted to each pad's depths gives the face's
normal in the TCP frame, ``(nx, nz) / ny = (slope_right - slope_left) / 2`` (the pads face
each other, so the slopes of one face pair have opposite signs), and the hand turns by the
whole angle that brings the closing axis onto it. A rim's round edge, which a patch only a
taxel or two wide touches, has no face to fit: there the patches' offset decides as above.

Tilted far enough (25 degrees or more, as a normal estimated on a rim's round crown makes
it), the second pad meets the face with its very edge, off the taxel grid, and reads
nothing although its finger is stopped on the object. One pad reading a deep patch off
centre along x while the other reads nothing, the fingers apart, is read as a tilt about
TCP z: the silent pad's patch is put on its grid's side edge opposite the read patch, and
the hand turns as above.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from pvp import se3
from pvp.errors import ConfigError

logger = logging.getLogger(__name__)

ContactStatus = Literal["full", "partial", "no_contact", "empty"]


@dataclass(frozen=True)
class TactileConfig:
    """Thresholds of the TR module.

    Attributes:
        threshold: Penetration (m) above which a taxel is active.
        pitch: Taxel spacing (m).
        min_active_taxels: Fewer active taxels than this in either pad is partial contact
            (about 20 of 100 separates shallow from deep rim grasps).
        min_rows: Fewer rows covered than this is partial contact.
        ideal_rows: Rows from the fingertip the correction aims to cover (>= min_rows).
        max_step: Largest correction along the approach (m).
        max_lateral_step: Largest correction along TCP x (m).
        no_contact_step: Push along +z (m) when neither pad feels anything.
        min_object_width: Finger opening (m) below which the hand holds nothing.
        min_tilt_offset: Distance (m) between the two pads' patch centroids, along the pads,
            from which partial contact is read as a tilted grasp and corrected by a turn.
        max_rotation_step_deg: Largest turn of one regrasp (degrees).
        min_face_span: Rows and columns a patch must span on both pads for its depths to
            give the face's slope.
        min_tilt_deg: A face sloping less than this against the pads is square to them (about
            twice the slope one ``threshold`` step of depth makes across a 3-taxel patch).
    """

    threshold: float = 1e-4
    pitch: float = 0.002
    min_active_taxels: int = 20
    min_rows: int = 5
    ideal_rows: int = 8
    max_step: float = 0.015
    max_lateral_step: float = 0.01
    no_contact_step: float = 0.01
    min_object_width: float = 0.001
    min_tilt_offset: float = 0.008
    max_rotation_step_deg: float = 12.0
    min_face_span: int = 3
    min_tilt_deg: float = 3.0

    def __post_init__(self) -> None:
        for name in ("threshold", "pitch", "max_step", "no_contact_step"):
            if not getattr(self, name) > 0.0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.max_lateral_step < 0.0 or self.min_object_width < 0.0:
            raise ConfigError("max_lateral_step and min_object_width must be >= 0")
        if not (self.min_tilt_offset > 0.0 and 0.0 <= self.max_rotation_step_deg <= 45.0):
            raise ConfigError(
                "need min_tilt_offset > 0 and 0 <= max_rotation_step_deg <= 45, got "
                f"{self.min_tilt_offset}, {self.max_rotation_step_deg}"
            )
        if self.min_face_span < 2 or not 0.0 <= self.min_tilt_deg <= 45.0:
            raise ConfigError(
                "need min_face_span >= 2 (a plane needs two taxels each way) and "
                f"0 <= min_tilt_deg <= 45, got {self.min_face_span}, {self.min_tilt_deg}"
            )
        if self.min_active_taxels < 1 or not 1 <= self.min_rows <= self.ideal_rows:
            raise ConfigError(
                "need min_active_taxels >= 1 and 1 <= min_rows <= ideal_rows, got "
                f"{self.min_active_taxels}, {self.min_rows}, {self.ideal_rows}"
            )
        if self.no_contact_step > self.max_step:
            raise ConfigError(
                f"no_contact_step ({self.no_contact_step}) must not exceed max_step "
                f"({self.max_step})"
            )


@dataclass(frozen=True)
class ContactRegion:
    """The contact region of one pad.

    Attributes:
        mask: (rows, cols) bool, active taxels of the kept components.
        active_taxels: Number of active taxels.
        area_fraction: ``active_taxels / (rows * cols)``.
        centroid: (x, z) in pad coordinates (m); NaN when there is no contact.
        bbox: ``(row, col, height, width)`` of the region in taxels; zeros when empty.
        rows_covered: Distinct rows holding active taxels.
        far_row: Largest active row index (toward the palm); -1 when empty.
        components: Connected components kept.
    """

    mask: np.ndarray
    active_taxels: int
    area_fraction: float
    centroid: tuple[float, float]
    bbox: tuple[int, int, int, int]
    rows_covered: int
    far_row: int
    components: int


@dataclass(frozen=True)
class GraspAssessment:
    """Whether a grasp is stable enough for PvP, and how to fix it if not.

    Attributes:
        status: ``"full"``, ``"partial"``, ``"no_contact"`` (both pads read nothing while the
            fingers are apart: e.g. a pinch at the pad's very edge) or ``"empty"`` (the
            fingers closed on nothing).
        full_contact: ``status == "full"``.
        active_taxels: (left, right) active taxel counts.
        correction: (4, 4) TCP-frame delta; the regrasp target is ``T_tcp @ correction``.
            Identity when full or empty.
        regions: (left, right) contact regions.
    """

    status: ContactStatus
    full_contact: bool
    active_taxels: tuple[int, int]
    correction: np.ndarray
    regions: tuple[ContactRegion, ContactRegion]


def contact_region(
    image: np.ndarray, threshold: float, pitch: float = 0.002, min_component_taxels: int = 1
) -> ContactRegion:
    """Threshold a tactile image and describe its contact region.

    Args:
        image: (rows, cols) penetration depths (m).
        threshold: Active when the depth exceeds this (m).
        pitch: Taxel spacing (m).
        min_component_taxels: Components smaller than this are noise and dropped.

    Returns:
        The region: counts, centroid in pad coordinates, bounding box, rows covered.
    """
    img = np.asarray(image, dtype=np.float64)
    if img.ndim != 2 or img.size == 0:
        raise ConfigError(f"a tactile image must be a non-empty 2-D array, got {img.shape}")
    rows, cols = img.shape
    binary = (np.nan_to_num(img, nan=0.0) > threshold).astype(np.uint8)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=8)
    keep = [i for i in range(1, count) if stats[i, cv2.CC_STAT_AREA] >= min_component_taxels]
    mask = np.isin(labels, keep)
    active = int(mask.sum())
    if active == 0:
        return ContactRegion(mask, 0, 0.0, (np.nan, np.nan), (0, 0, 0, 0), 0, -1, 0)
    m = cv2.moments(mask.astype(np.uint8), binaryImage=True)
    col_c, row_c = m["m10"] / m["m00"], m["m01"] / m["m00"]
    centroid = ((col_c - (cols - 1) / 2) * pitch, ((rows - 1) / 2 - row_c) * pitch)
    x, y, w, h = cv2.boundingRect(mask.astype(np.uint8))
    active_rows = np.flatnonzero(mask.any(axis=1))
    return ContactRegion(
        mask=mask,
        active_taxels=active,
        area_fraction=active / float(rows * cols),
        centroid=(float(centroid[0]), float(centroid[1])),
        bbox=(int(y), int(x), int(h), int(w)),
        rows_covered=len(active_rows),
        far_row=int(active_rows.max()),
        components=len(keep),
    )


def _delta(dx: float, dz: float) -> np.ndarray:
    return se3.make_pose(np.array([dx, 0.0, dz]))


def _edge_opposite(region: ContactRegion, pitch: float) -> tuple[float, float] | None:
    """Where a silent pad's patch lies when the other pad reads ``region``: on the grid's
    side edge opposite the patch's offset along x, level with it; None without an offset."""
    cx, cz = region.centroid
    if abs(cx) < pitch / 2:
        return None
    cols = region.mask.shape[1]
    return float(-np.sign(cx) * cols * pitch / 2), cz


def _patch_centroids(
    left: ContactRegion, right: ContactRegion, cfg: TactileConfig, held: bool
) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """Both pads' patch centroids, a silent pad's inferred, or None when not a tilt.

    A tilted slab that one pad reads deep (``min_rows`` rows or more) while the other pad
    reads nothing, with the fingers stopped apart (``held``), touches that other pad off its
    taxel grid (its edge sees nothing once the face leans away by more than the membrane's
    depth): at the far side, so its patch is put on the grid's side edge opposite the read
    one. A deep patch spans the pad's length, so only its offset along x tells the tilt.
    """
    if left.active_taxels and right.active_taxels:
        return left.centroid, right.centroid
    read = left if left.active_taxels else right
    if not held or read.rows_covered < cfg.min_rows:  # a fingertip pinch: go deeper first
        return None
    edge = _edge_opposite(read, cfg.pitch)
    if edge is None:
        return None
    return (read.centroid, edge) if read is left else (edge, read.centroid)


def face_slope(
    image: np.ndarray, region: ContactRegion, pitch: float, min_span: int
) -> tuple[float, float] | None:
    """(d depth / dx, d depth / dz) of the plane through a patch's depths, in pad coordinates;
    None when the patch spans fewer than ``min_span`` rows or columns (no face to fit)."""
    rows, cols = np.nonzero(region.mask)
    if len(np.unique(rows)) < min_span or len(np.unique(cols)) < min_span:
        return None
    n_rows, n_cols = region.mask.shape
    x = (cols - (n_cols - 1) / 2) * pitch
    z = ((n_rows - 1) / 2 - rows) * pitch
    design = np.column_stack([np.ones(len(x)), x, z])
    (_, dx, dz), *_ = np.linalg.lstsq(design, np.asarray(image)[rows, cols], rcond=None)
    return float(dx), float(dz)


def face_tilt(
    images: tuple[np.ndarray, np.ndarray],
    regions: tuple[ContactRegion, ContactRegion],
    cfg: TactileConfig,
) -> np.ndarray | None:
    """The rotation vector (TCP frame) that turns the closing axis onto the normal of the face
    both pads press on; None unless both patches are wide enough to fit a face to."""
    pairs = zip(images, regions, strict=True)
    slopes = [face_slope(im, r, cfg.pitch, cfg.min_face_span) for im, r in pairs]
    if slopes[0] is None or slopes[1] is None:
        return None
    (left_dx, left_dz), (right_dx, right_dz) = slopes
    nx, nz = (right_dx - left_dx) / 2, (right_dz - left_dz) / 2  # over ny
    size = float(np.hypot(nx, nz))
    if size == 0.0:
        return np.zeros(3)
    return np.array([nz, 0.0, -nx]) / size * np.arctan(size)


def _face_turn(tilt: np.ndarray, cfg: TactileConfig) -> np.ndarray | None:
    """The turn by a face's tilt (at most one step), or None when the face is square."""
    angle = float(np.linalg.norm(tilt))
    if angle < np.deg2rad(cfg.min_tilt_deg):
        return None
    step = min(angle, np.deg2rad(cfg.max_rotation_step_deg))
    return se3.make_pose(np.zeros(3), se3.rotvec_to_matrix(tilt / angle * step))


def _tilt_correction(
    left: ContactRegion, right: ContactRegion, opening: float | None, cfg: TactileConfig
) -> np.ndarray | None:
    """The turn that lines the pads up with a slab they touch at opposite ends, or None."""
    held = opening is not None and opening > cfg.min_object_width
    centroids = _patch_centroids(left, right, cfg, held)
    if centroids is None:
        return None
    (lx, lz), (rx, rz) = centroids
    dx, dz = lx - rx, lz - rz
    apart = float(np.hypot(dx, dz))
    if apart < cfg.min_tilt_offset:
        return None
    # Without a measured opening the turn is as large as one step allows (atan(1) / 2 > 12 deg).
    width = opening if held else apart
    angle = min(0.5 * np.arctan2(apart, width), np.deg2rad(cfg.max_rotation_step_deg))
    axis = np.array([-dz, 0.0, dx]) / apart
    return se3.make_pose(np.zeros(3), se3.rotvec_to_matrix(axis * angle))


def assess_grasp(
    left: np.ndarray,
    right: np.ndarray,
    cfg: TactileConfig | None = None,
    finger_width: float | None = None,
) -> GraspAssessment:
    """Decide full vs partial contact from both pads and compute the regrasp correction.

    Args:
        left: (rows, cols) tactile image of one pad.
        right: (rows, cols) tactile image of the other pad (same conventions).
        cfg: Thresholds; defaults when None.
        finger_width: Current finger opening (m), if known. Below ``min_object_width`` the
            hand is empty (and pad-on-pad contact must not read as "full").

    Returns:
        The assessment. For partial contact on a face tilted against the pads (the slope of
        both pads' depths; where no face fits, the patches at opposite ends of the pads) the
        correction turns the hand about the TCP (module docstring);
        otherwise it moves the TCP along +z by the missing rows times the pitch (clamped to
        ``max_step``) and along x to re-centre the patch (clamped to ``max_lateral_step``).
    """
    cfg = cfg or TactileConfig()
    regions = (
        contact_region(left, cfg.threshold, cfg.pitch),
        contact_region(right, cfg.threshold, cfg.pitch),
    )
    counts = (regions[0].active_taxels, regions[1].active_taxels)
    if finger_width is not None and finger_width < cfg.min_object_width:
        logger.info("tactile: fingers closed on nothing (width %.4f m)", finger_width)
        return GraspAssessment("empty", False, counts, np.eye(4), regions)
    touching = [r for r in regions if r.active_taxels > 0]
    if not touching:
        logger.info("tactile: no contact on either pad; pushing %.3f m deeper", cfg.no_contact_step)
        return GraspAssessment(
            "no_contact", False, counts, _delta(0.0, cfg.no_contact_step), regions
        )
    full = all(
        r.active_taxels >= cfg.min_active_taxels and r.rows_covered >= cfg.min_rows for r in regions
    )
    if full:
        return GraspAssessment("full", True, counts, np.eye(4), regions)
    tilt = face_tilt((left, right), regions, cfg)
    if tilt is not None:
        turn = _face_turn(tilt, cfg)
    else:
        turn = _tilt_correction(regions[0], regions[1], finger_width, cfg)
    if turn is not None:
        logger.info("tactile: tilted grasp %s, turning the hand", counts)
        return GraspAssessment("partial", False, counts, turn, regions)
    # Rows covered from the fingertip = far_row + 1; the worse pad decides.
    covered = min(r.far_row + 1 for r in touching)
    dz = float(np.clip((cfg.ideal_rows - covered) * cfg.pitch, 0.0, cfg.max_step))
    dx = float(np.mean([r.centroid[0] for r in touching]))
    dx = float(np.clip(dx, -cfg.max_lateral_step, cfg.max_lateral_step))
    logger.info("tactile: partial contact %s, correction dz=%.4f dx=%.4f m", counts, dz, dx)
    return GraspAssessment("partial", False, counts, _delta(dx, dz), regions)


def tactile_to_image(image: np.ndarray, scale: int = 20, vmax: float | None = None) -> np.ndarray:
    """A tactile image as an upscaled 8-bit grey image (for saving PNGs).

    Args:
        image: (rows, cols) penetration depths (m).
        scale: Pixels per taxel (nearest-neighbour upscaling keeps taxels crisp).
        vmax: Depth shown as white; the image's maximum when None.

    Returns:
        (rows * scale, cols * scale) uint8, row 0 (fingertip) at the top.
    """
    if scale < 1:
        raise ConfigError(f"scale must be >= 1, got {scale}")
    img = np.nan_to_num(np.asarray(image, dtype=np.float64), nan=0.0)
    top = float(img.max()) if vmax is None else float(vmax)
    grey = np.zeros_like(img) if top <= 0.0 else np.clip(img / top, 0.0, 1.0)
    small = np.rint(grey * 255.0).astype(np.uint8)
    rows, cols = small.shape
    return cv2.resize(small, (cols * scale, rows * scale), interpolation=cv2.INTER_NEAREST)
