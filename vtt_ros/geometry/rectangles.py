"""Oriented rectangles given as boxes ``[..., 5]`` = (centre x, centre y, yaw, length, width): overlap without
corners (the box-parameter form of the separating-axis test, elementwise, for many pairs at once)."""

from __future__ import annotations

import numpy as np


def rectangles_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise overlap of boxes ``a``, ``b`` ``[..., 5]`` (numpy broadcasting) -> bool ``[...]``.

    Same verdict as :func:`vtt_ros.geometry.boxes.boxes_overlap` on the corners (touching counts as overlapping)
    up to rounding: two rectangles are apart iff one of the four edge directions separates them, i.e.
    ``|d . u| > r_a(u) + r_b(u)`` with ``d`` the centre offset and ``r(u) = l/2 |cos| + w/2 |sin|`` the projection
    radius of a box on the unit axis ``u``. Only elementwise operations: fast for thousands of pairs.
    """
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    ca, sa, cb, sb = np.cos(a[..., 2]), np.sin(a[..., 2]), np.cos(b[..., 2]), np.sin(b[..., 2])
    hla, hwa, hlb, hwb = 0.5 * a[..., 3], 0.5 * a[..., 4], 0.5 * b[..., 3], 0.5 * b[..., 4]
    c = np.abs(ca * cb + sa * sb)  # |cos| of the angle between the two headings
    s = np.abs(sa * cb - ca * sb)  # |sin| of it
    apart = np.abs(dx * ca + dy * sa) > hla + hlb * c + hwb * s  # a's heading
    apart |= np.abs(-dx * sa + dy * ca) > hwa + hlb * s + hwb * c  # a's left
    apart |= np.abs(dx * cb + dy * sb) > hlb + hla * c + hwa * s  # b's heading
    apart |= np.abs(-dx * sb + dy * cb) > hwb + hla * s + hwa * c  # b's left
    return ~apart
