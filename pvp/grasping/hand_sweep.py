"""The antipodal sampler's last check, compiled: where along the approach the hand can stop.

For each candidate the sampler hands over its neighbourhood in the hand frame (x along the
pads' width, y the closing axis, z the approach, origin at the contacts) and which of those
points lie on the grasped object. From the sampled depth towards the shallowest allowed, the
first TCP depth whose pads hold enough of the object, whose fingers and housing miss the
object outside the pads, and whose hand misses every other object is the grasp; a depth that
fails on the object itself ends the search (going shallower would only hold less of it).

The hand-frame coordinates come from numpy (its BLAS product, which the grasp pose is also
built from); the kernel only compares them and does plain IEEE arithmetic on them, so a
candidate's depth and pose do not depend on how the kernel was compiled.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pvp.sim.panda import HandBox

# Columns of the geometry row passed to the kernel.
PAD_WIDTH, PAD_LENGTH, FINGER_THICKNESS, COLLISION_MARGIN, MIN_PAD_FILL = range(5)
SHALLOWEST_DEPTH, DEPTH_STEP = 5, 6  # shallowest: NaN when a sampled depth is never raised


def box_table(boxes: tuple[HandBox, ...]) -> np.ndarray:
    """(B, 6) rows ``half_x, y_inner, y_outer, z_near, z_far, on_finger`` of the hand boxes."""
    rows = [(b.half_x, b.y[0], b.y[1], b.z[0], b.z[1], float(b.on_finger)) for b in boxes]
    return np.asarray(rows, dtype=np.float64).reshape(-1, 6)


@njit(cache=True)
def depth_ladder(depth: float, floor: float, step: float) -> np.ndarray:
    """``np.arange(depth, floor - 1e-9, -step)``, value for value (numpy's own arithmetic)."""
    stop = floor - 1e-9
    n = int(math.ceil((stop - depth) / -step))
    out = np.empty(max(n, 0))
    if n <= 0:
        return out
    out[0] = depth
    if n > 1:
        out[1] = depth + -step
        delta = out[1] - depth
        for i in range(2, n):
            out[i] = depth + i * delta
    return out


@njit(cache=True)
def _pad_fill(rel, held, pad_width, pad_length, tcp_z) -> float:
    cells = np.zeros(16, dtype=np.bool_)
    for i in range(rel.shape[0]):
        if not held[i]:
            continue
        gx = math.floor((rel[i, 0] / pad_width + 0.5) * 4)
        gz = math.floor(((rel[i, 2] - tcp_z) / pad_length + 0.5) * 4)
        if 0 <= gx < 4 and 0 <= gz < 4:
            cells[int(gx) * 4 + int(gz)] = True
    return cells.sum() / 16.0


@njit(cache=True)
def _hits_hand(rel, which, boxes, opening, tcp_z) -> bool:
    for i in range(rel.shape[0]):
        if not which[i]:
            continue
        across, along = abs(rel[i, 0]), abs(rel[i, 1])
        behind = rel[i, 2] - tcp_z
        for b in range(boxes.shape[0]):
            base = opening / 2 if boxes[b, 5] != 0.0 else 0.0
            if (
                across <= boxes[b, 0]
                and along >= base + boxes[b, 1]
                and along <= base + boxes[b, 2]
                and behind >= boxes[b, 3]
                and behind <= boxes[b, 4]
            ):
                return True
    return False


@njit(cache=True)
def _touches(rel, slab, which, boxes, opening, tcp_z, pad_length) -> bool:
    """Whether a point in ``which`` lies where the open hand would be: the fingers' columns
    down to their tips, or a hand box."""
    reach = tcp_z + pad_length / 2
    for i in range(rel.shape[0]):
        if which[i] and slab[i] and rel[i, 2] <= reach:
            return True
    return _hits_hand(rel, which, boxes, opening, tcp_z)


@njit(cache=True)
def _clear_depth(rel, same, width, opening, depth, geometry, boxes):
    """``(found, tcp_z, pad fill)`` of one candidate (see the module's docstring)."""
    pad_width, pad_length = geometry[PAD_WIDTH], geometry[PAD_LENGTH]
    half = opening / 2 + geometry[FINGER_THICKNESS]
    n = rel.shape[0]
    slab = np.empty(n, dtype=np.bool_)
    between = np.empty(n, dtype=np.bool_)
    outline, any_own = np.inf, False
    for i in range(n):
        slab[i] = abs(rel[i, 0]) <= pad_width / 2 and abs(rel[i, 1]) <= half
        between[i] = abs(rel[i, 1]) <= width / 2 + geometry[COLLISION_MARGIN]
        if slab[i] and same[i]:
            any_own = True
            outline = min(outline, rel[i, 2])
    if not any_own:
        return False, 0.0, 0.0
    own = same & ~between
    others = ~same
    held = slab & same & between
    shallowest = geometry[SHALLOWEST_DEPTH]
    floor = depth if math.isnan(shallowest) else min(depth, shallowest)
    for d in depth_ladder(depth, floor, geometry[DEPTH_STEP]):
        tcp_z = outline + d
        if abs(tcp_z) > pad_length / 2:  # contacts (at z = 0) must touch the pads
            return False, 0.0, 0.0
        fill = _pad_fill(rel, held, pad_width, pad_length, tcp_z)
        if fill < geometry[MIN_PAD_FILL] or _touches(
            rel, slab, own, boxes, opening, tcp_z, pad_length
        ):
            return False, 0.0, 0.0  # e.g. a steep stretch of a rim, or an edge
        if not _touches(rel, slab, others, boxes, opening, tcp_z, pad_length):
            return True, tcp_z, fill
    return False, 0.0, 0.0


@njit(cache=True)
def clear_depths(rel, same, offsets, widths, openings, depths, geometry, boxes):
    """The depth search for a batch of candidates.

    Args:
        rel: (M, 3) every candidate's neighbourhood in its hand frame, one after another.
        same: (M,) whether each point lies on the candidate's object.
        offsets: (S + 1,) candidate k's rows are ``offsets[k]:offsets[k + 1]``.
        widths, openings, depths: (S,) contact width, hand opening, sampled TCP depth past
            the outline.
        geometry: The pads' and the search's numbers (the column constants above).
        boxes: :func:`box_table` of the hand.

    Returns:
        ``(found, tcp_z, fill)``: (S,) bool, and for the found ones the TCP's hand-frame z
        and the pads' fill.
    """
    s = len(widths)
    found = np.zeros(s, dtype=np.bool_)
    tcp_z = np.zeros(s)
    fill = np.zeros(s)
    for k in range(s):
        a, b = offsets[k], offsets[k + 1]
        found[k], tcp_z[k], fill[k] = _clear_depth(
            rel[a:b], same[a:b], widths[k], openings[k], depths[k], geometry, boxes
        )
    return found, tcp_z, fill
