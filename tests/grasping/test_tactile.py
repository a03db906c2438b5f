"""Tactile regrasp: contact regions, full/partial decisions and corrections."""

from __future__ import annotations

import numpy as np
import pytest

from pvp import se3
from pvp.errors import ConfigError
from pvp.grasping.tactile import TactileConfig, assess_grasp, contact_region, tactile_to_image


def _patch(rows: slice, cols: slice = slice(None), depth: float = 5e-4) -> np.ndarray:
    img = np.zeros((10, 10))
    img[rows, cols] = depth
    return img


def test_region_of_a_fingertip_patch() -> None:
    region = contact_region(_patch(slice(0, 2), slice(2, 6)), threshold=1e-4)
    assert region.active_taxels == 8
    assert region.area_fraction == pytest.approx(0.08)
    assert region.bbox == (0, 2, 2, 4)
    assert region.rows_covered == 2 and region.far_row == 1
    # Columns 2..5 centre at col 3.5 -> x = (3.5 - 4.5) * 2 mm; rows 0..1 -> z = 4 * 2 mm.
    assert region.centroid == pytest.approx((-0.002, 0.008))


def test_depth_below_threshold_is_not_contact() -> None:
    region = contact_region(_patch(slice(None), depth=5e-5), threshold=1e-4)
    assert region.active_taxels == 0 and np.isnan(region.centroid[0])


def test_shallow_grasp_is_partial_with_positive_z_correction() -> None:
    cfg = TactileConfig()
    shallow = _patch(slice(0, 2))  # 20 taxels: enough by count, too few rows
    result = assess_grasp(shallow, shallow, cfg)
    assert result.status == "partial" and not result.full_contact
    assert result.active_taxels == (20, 20)
    dz = result.correction[2, 3]
    assert dz == pytest.approx((cfg.ideal_rows - 2) * cfg.pitch)
    assert abs(result.correction[0, 3]) < 1e-12  # patch spans the full width: centred
    np.testing.assert_allclose(result.correction[:3, :3], np.eye(3))
    # After the push the pads would cover the ideal rows: a full grasp.
    deeper = _patch(slice(0, 2 + round(dz / cfg.pitch)))
    assert assess_grasp(deeper, deeper, cfg).full_contact


def test_full_patch_is_full_with_zero_correction() -> None:
    full = _patch(slice(0, 9), depth=3e-4)
    result = assess_grasp(full, full * 2.0)
    assert result.status == "full" and result.full_contact
    np.testing.assert_allclose(result.correction, np.eye(4), atol=1e-12)


def test_counting_not_summing_decides() -> None:
    # A deep, hard press on few taxels is still partial; a light wide touch is full.
    hard = _patch(slice(0, 1), slice(0, 10), depth=5e-3)
    light = _patch(slice(0, 8), depth=2e-4)
    assert assess_grasp(hard, hard).status == "partial"
    assert assess_grasp(light, light).status == "full"


def test_off_centre_patch_is_recentred_and_steps_are_clamped() -> None:
    cfg = TactileConfig(max_lateral_step=0.004)
    side = _patch(slice(0, 1), slice(7, 10))  # x = (8 - 4.5) * 2 mm = 7 mm
    result = assess_grasp(side, side, cfg)
    assert result.status == "partial"
    assert result.correction[0, 3] == pytest.approx(0.004)
    assert result.correction[2, 3] == pytest.approx(min(7 * cfg.pitch, cfg.max_step))


def _rotvec(pose: np.ndarray) -> np.ndarray:
    rot = pose[:3, :3]
    angle = np.arccos(np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0))
    axis = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    return axis / (2.0 * np.sin(angle)) * angle


def test_where_no_face_fits_patches_at_opposite_ends_turn_the_hand_about_the_tcp() -> None:
    cfg = TactileConfig()
    # A slab turned about TCP z, touched with its edges (patches two taxels wide): the left
    # pad (+y) touches at +x, the right pad at -x.
    left, right = _patch(slice(0, 6), slice(8, 10)), _patch(slice(0, 6), slice(0, 2))
    yaw = assess_grasp(left, right, cfg, finger_width=0.018)
    assert yaw.status == "partial"
    np.testing.assert_allclose(yaw.correction[:3, 3], 0.0, atol=1e-12)  # about the TCP
    r = _rotvec(yaw.correction)
    assert r[2] > 0.0 and abs(r[0]) < 1e-9 and abs(r[1]) < 1e-9
    # Half the tilt a 16 mm offset across an 18 mm opening means, within the step limit.
    assert np.linalg.norm(r) == pytest.approx(
        min(0.5 * np.arctan2(0.016, 0.018), np.deg2rad(cfg.max_rotation_step_deg))
    )
    # Turned about TCP x: the left patch towards the palm (-z, high rows), the right one at
    # the fingertip; the turn about +x. Swapping the pads reverses every turn.
    left, right = _patch(slice(8, 10)), _patch(slice(0, 2))
    pitch = _rotvec(assess_grasp(left, right, cfg, finger_width=0.018).correction)
    assert pitch[0] > 0.0 and abs(pitch[2]) < 1e-9
    back = _rotvec(assess_grasp(right, left, cfg, finger_width=0.018).correction)
    np.testing.assert_allclose(back, -pitch, atol=1e-12)
    # Patches side by side at the fingertip are a shallow grasp, not a tilt: no turn.
    shallow = assess_grasp(_patch(slice(0, 2), slice(2, 8)), _patch(slice(0, 2)), cfg)
    np.testing.assert_allclose(shallow.correction[:3, :3], np.eye(3))
    assert shallow.correction[2, 3] > 0.0


def _corner_of_a_face(normal: np.ndarray, side: int, taxels: int = 12) -> np.ndarray:
    """Depths on one pad (side +1: left, at TCP +y; -1: right) of a face with unit ``normal``
    (TCP frame), sunk just far enough for ``taxels`` taxels to read it: a partial patch."""
    pitch, rows, cols = 0.002, 10, 10
    z, x = np.meshgrid(((rows - 1) / 2 - np.arange(rows)) * pitch, (np.arange(cols) - 4.5) * pitch)
    rise = -side * (normal[0] * x.T + normal[2] * z.T) / normal[1]
    sink = TactileConfig().threshold - np.sort(rise, axis=None)[-taxels - 1]
    return np.maximum(sink + rise, 0.0)


@pytest.mark.parametrize("seed", range(6))
def test_a_face_tilted_against_both_pads_turns_the_hand_onto_its_normal(seed: int) -> None:
    rng = np.random.default_rng(seed)
    # Tilted about an axis between TCP x and z, so each pad reads a corner of the face.
    heading = rng.uniform(np.deg2rad(30.0), np.deg2rad(60.0)) + rng.integers(4) * np.pi / 2
    angle = np.deg2rad(rng.uniform(4.0, 11.0))
    tilt = np.array([np.cos(heading), 0.0, np.sin(heading)]) * angle
    normal = se3.rotvec_to_matrix(tilt) @ np.array([0.0, 1.0, 0.0])
    left, right = _corner_of_a_face(normal, 1), _corner_of_a_face(normal, -1)
    result = assess_grasp(left, right, TactileConfig(), finger_width=0.016)
    assert result.status == "partial"
    np.testing.assert_allclose(_rotvec(result.correction), tilt, atol=1e-9)
    np.testing.assert_allclose(result.correction[:3, 3], 0.0, atol=1e-12)


def test_a_face_square_to_the_pads_reads_as_a_shallow_grasp_whatever_the_patches_offset() -> None:
    # Flat depths at opposite ends of the pads: the face is square, only the patches are
    # offset (a rim's curve), so the hand goes deeper instead of turning.
    left, right = _patch(slice(0, 4), slice(6, 10)), _patch(slice(0, 4), slice(0, 4))
    result = assess_grasp(left, right, TactileConfig(), finger_width=0.016)
    assert result.status == "partial"
    np.testing.assert_allclose(result.correction[:3, :3], np.eye(3))
    assert result.correction[2, 3] > 0.0
    # The same patches on a face sloping 6 degrees about the approach turn the hand.
    slope = np.tan(np.deg2rad(6.0)) * (np.arange(10) - 4.5) * 0.002
    left, right = left + slope * (left > 0), right - slope * (right > 0)
    sloped = assess_grasp(left, right, finger_width=0.016)
    assert np.degrees(np.linalg.norm(_rotvec(sloped.correction))) == pytest.approx(6.0, abs=0.01)


def test_no_contact_pushes_deeper_and_empty_hand_does_not() -> None:
    zero = np.zeros((10, 10))
    cfg = TactileConfig()
    none = assess_grasp(zero, zero, cfg, finger_width=0.015)
    assert none.status == "no_contact"
    assert 0.0 < none.correction[2, 3] <= cfg.max_step
    full = _patch(slice(None))
    empty = assess_grasp(full, full, cfg, finger_width=0.0)  # pads pressed on each other
    assert empty.status == "empty" and not empty.full_contact
    np.testing.assert_allclose(empty.correction, np.eye(4))


def test_tactile_to_image_upscales_to_uint8() -> None:
    img = tactile_to_image(_patch(slice(0, 2)), scale=8)
    assert img.shape == (80, 80) and img.dtype == np.uint8
    assert img[:16].min() == 255 and img[16:].max() == 0
    assert tactile_to_image(np.zeros((10, 10))).max() == 0


@pytest.mark.parametrize(
    "kwargs",
    [
        {"threshold": 0.0},
        {"min_rows": 9, "ideal_rows": 8},
        {"no_contact_step": 0.1},
        {"min_tilt_offset": 0.0},
        {"max_rotation_step_deg": 60.0},
    ],
)
def test_bad_tactile_config_is_rejected(kwargs: dict) -> None:
    with pytest.raises(ConfigError):
        TactileConfig(**kwargs)


def test_a_silent_pad_opposite_a_deep_patch_is_read_as_a_tilt() -> None:
    """Tilted far, the right pad meets the slab with its edge, off the grid, and reads
    nothing: the hand turns as it does when that edge shows on the grid."""
    cfg = TactileConfig()
    left = _patch(slice(0, 8), slice(6, 10))  # deep, at +x
    seen = assess_grasp(left, _patch(slice(0, 8), slice(0, 1)), cfg, finger_width=0.024)
    silent = assess_grasp(left, np.zeros((10, 10)), cfg, finger_width=0.024)
    assert silent.status == "partial" and silent.active_taxels == (32, 0)
    np.testing.assert_allclose(silent.correction[:3, 3], 0.0, atol=1e-12)  # about the TCP
    turn, seen_turn = _rotvec(silent.correction), _rotvec(seen.correction)
    assert turn[2] > 0.0  # about the approach, the way that lines the pads up
    np.testing.assert_allclose(turn / np.linalg.norm(turn), seen_turn / np.linalg.norm(seen_turn))
    assert np.linalg.norm(turn) >= np.linalg.norm(seen_turn)  # the edge is past the last taxel
    # The mirror case: the left pad silent, the right pad's patch at -x, the same turn.
    mirror = assess_grasp(np.zeros((10, 10)), left[:, ::-1], cfg, finger_width=0.024)
    np.testing.assert_allclose(_rotvec(mirror.correction), turn, atol=1e-12)


def test_a_silent_pad_opposite_a_fingertip_pinch_still_goes_deeper() -> None:
    cfg = TactileConfig()
    pinch = _patch(slice(0, 2), slice(6, 10))  # two rows at the fingertip
    result = assess_grasp(pinch, np.zeros((10, 10)), cfg, finger_width=0.024)
    np.testing.assert_allclose(result.correction[:3, :3], np.eye(3))
    assert result.correction[2, 3] > 0.0
    # Without a measured opening nothing says the silent finger is stopped on the object.
    deep = _patch(slice(0, 8), slice(6, 10))
    unknown = assess_grasp(deep, np.zeros((10, 10)), cfg)
    np.testing.assert_allclose(unknown.correction[:3, :3], np.eye(3))
