"""geometry.rectangles: the box-parameter overlap test agrees with the corner SAT (boxes_overlap)."""

from __future__ import annotations

import numpy as np

from vtt_ros.geometry import boxes_corners, boxes_overlap
from vtt_ros.geometry.rectangles import rectangles_overlap


def test_rectangles_overlap_agrees_with_the_corner_test_on_random_pairs():
    rng = np.random.default_rng(3)
    n = 4000
    a = np.column_stack([rng.uniform(-4, 4, n), rng.uniform(-4, 4, n), rng.uniform(-np.pi, np.pi, n),
                         rng.uniform(0.5, 6, n), rng.uniform(0.5, 3, n)])
    b = np.column_stack([rng.uniform(-4, 4, n), rng.uniform(-4, 4, n), rng.uniform(-np.pi, np.pi, n),
                         rng.uniform(0.5, 6, n), rng.uniform(0.5, 3, n)])
    expected = boxes_overlap(boxes_corners(a), boxes_corners(b))
    assert 0.2 < expected.mean() < 0.8  # both outcomes are well represented
    np.testing.assert_array_equal(rectangles_overlap(a, b), expected)


def test_rectangles_overlap_known_cases_and_broadcasting():
    ego = np.array([0.0, 0.0, 0.0, 4.0, 2.0])
    others = np.array([[3.9, 0.0, 0.0, 4.0, 2.0],  # bumper to bumper, 0.1 m overlap
                       [4.1, 0.0, 0.0, 4.0, 2.0],  # 0.1 m apart
                       [0.0, 2.5, np.pi / 2, 1.0, 1.0],  # beside, apart
                       [3.0, 3.0, np.pi / 4, 4.0, 1.0]])  # diagonal, near the corner: apart
    assert rectangles_overlap(ego, others).tolist() == [True, False, False, False]
    assert rectangles_overlap(ego, others).tolist() == boxes_overlap(
        boxes_corners(np.broadcast_to(ego, others.shape)), boxes_corners(others)).tolist()
