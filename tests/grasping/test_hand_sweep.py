"""The compiled depth search: the same numbers as numpy's, and the hand's boxes as a table."""

import numpy as np

from pvp.grasping import hand_sweep
from pvp.sim.panda import hand_boxes


def test_the_depth_ladder_is_numpys_arange_value_for_value():
    rng = np.random.default_rng(5)
    for _ in range(2000):
        depth = rng.uniform(0.0, 0.03)
        floor = rng.choice([depth, rng.uniform(0.0, depth)])
        step = rng.choice([0.002, rng.uniform(0.0005, 0.004)])
        expected = np.arange(depth, floor - 1e-9, -step)
        np.testing.assert_array_equal(hand_sweep.depth_ladder(depth, floor, step), expected)


def test_the_box_table_keeps_every_box_and_its_side():
    boxes = hand_boxes()
    table = hand_sweep.box_table(boxes)
    assert table.shape == (len(boxes), 6)
    for row, box in zip(table, boxes, strict=True):
        assert tuple(row) == (box.half_x, *box.y, *box.z, float(box.on_finger))
    assert hand_sweep.box_table(()).shape == (0, 6)


def test_a_point_on_the_housing_rejects_the_depth_and_a_shallower_one_clears():
    # An object filling the pads (its outline 16 mm before the contacts, so the sampled depth
    # puts the TCP on them) and another object's point where the housing sits at that depth:
    # the search steps back 2 mm at a time until the housing clears it.
    boxes = hand_sweep.box_table(hand_boxes())
    housing = next(b for b in hand_boxes() if not b.on_finger)
    gx, gz = np.meshgrid(np.linspace(-0.009, 0.009, 8), np.linspace(-0.016, 0.014, 12))
    plate = np.column_stack([gx.ravel(), np.zeros(gx.size), gz.ravel()])
    sampled = 0.016
    tcp_sampled = -0.016 + sampled
    # In the housing's footprint at the sampled depth, 3 mm inside its end nearest the TCP.
    bump = np.array([[0.0, (housing.y[0] + housing.y[1]) / 2, tcp_sampled + housing.z[1] - 0.003]])
    rel = np.vstack([plate, bump])
    same = np.r_[np.ones(len(plate), dtype=bool), False]
    geometry = np.array([0.02, 0.02, 0.008, 0.003, 0.5, 0.008, 0.002])
    args = (rel, same, np.array([0, len(rel)]), np.array([0.01]), np.array([0.02]))
    found, tcp_z, fill = hand_sweep.clear_depths(*args, np.array([sampled]), geometry, boxes)
    assert found[0] and fill[0] == 1.0
    assert tcp_z[0] == tcp_sampled - 2 * 0.002  # two steps back
    geometry[hand_sweep.SHALLOWEST_DEPTH] = np.nan  # the sampled depth only
    assert not hand_sweep.clear_depths(*args, np.array([sampled]), geometry, boxes)[0][0]
    rel[-1, 0] = housing.half_x + 0.005  # beside the housing: the sampled depth clears
    found, tcp_z, _ = hand_sweep.clear_depths(*args, np.array([sampled]), geometry, boxes)
    assert found[0] and tcp_z[0] == tcp_sampled
