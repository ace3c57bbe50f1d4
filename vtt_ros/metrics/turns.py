"""Turn bulge: how far a plan first swings *away* from the turn it is about to make (ROS-free, numpy).

For a frame whose expert future turns left or right, the bulge is the largest lateral excursion of the plan
opposite to the turn within its first ``within_s`` seconds, measured in the ego frame at the frame's time
(x forward, y left, metres): for a right turn the largest ``y > 0``, for a left turn the largest ``-y > 0``,
0 when the plan never leaves the turn's side. A plan that follows the road's curve has no bulge; one that first
drifts 1 m to the left before a right turn has 1 m.

Frames are classified by the expert's future (not the plan's), so expert and model plans are scored on the same
frames: the heading change of the expert's path from now to the end of its horizon must lie in
``[min_turn_rad, max_turn_rad]`` (U-turns, which may need to swing out, are excluded by default), and the path
may not first turn the other way by more than ``max_opposite_rad``. Why the last: a U-turn that does not finish
within the horizon starts with a deliberate swing to the outside (about 0.5-0.7 rad in the SUMO experts) and
ends below ``max_turn_rad``; counted as a left turn, it was the whole of the expert's left-turn "bulge" (p95
1.87 m on the 10 h test maps, every such frame from a log whose target was a U-turn). An outward *bulge* is a
sideways drift that keeps the heading; a path that turns 20 degrees away first is another manoeuvre.

Shapes: ``N`` frames, ``T`` waypoints each, every ``dt_s`` seconds from the frame time (the first waypoint is at
``dt_s``, not at 0, as in the planners' output and the training targets).
"""

from __future__ import annotations

import numpy as np

LEFT, RIGHT, NO_TURN = 1, -1, 0


def turn_directions(expert_xy_ego: np.ndarray, min_turn_rad: float = 0.6, max_turn_rad: float = 2.4,
                    min_path_m: float = 3.0, max_opposite_rad: float = 0.35) -> np.ndarray:
    """Int ``[N]``: LEFT (+1), RIGHT (-1) or NO_TURN (0) from the expert future ``[N, T, 2]`` in the ego frame.

    The heading along the path is that of its chords of at least 0.5 m, unwrapped from the ego frame's heading 0;
    the final heading must lie in ``[min_turn_rad, max_turn_rad]``, no heading on the way may exceed
    ``max_turn_rad`` (a U-turn that has finished is no left turn) and none may lie more than ``max_opposite_rad``
    on the other side (a U-turn's swing to the outside before it turns is no bulge). Frames whose expert moves
    less than ``min_path_m`` are NO_TURN.
    """
    xy = np.asarray(expert_xy_ego, dtype=float)[..., :2]
    full = np.concatenate([np.zeros((len(xy), 1, 2)), xy], axis=1)  # [N, T+1, 2] from the origin
    out = np.full(len(xy), NO_TURN, dtype=int)
    for i, points in enumerate(full):
        headings = _chord_headings(points, 0.5)
        if len(headings) == 0 or _path_length(points) < min_path_m:
            continue
        final, extreme = headings[-1], np.max(np.abs(headings))
        opposite = np.max(-np.sign(final) * headings)
        if min_turn_rad <= abs(final) <= max_turn_rad and extreme <= max_turn_rad and opposite <= max_opposite_rad:
            out[i] = int(np.sign(final))
    return out


def _path_length(points: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T)))


def _chord_headings(points: np.ndarray, chord_m: float) -> np.ndarray:
    """Unwrapped headings [K] (rad, relative to +x) of consecutive chords at least ``chord_m`` long of a
    polyline [P, 2] (standing samples are skipped)."""
    anchors, last = [0], points[0]
    for j in range(1, len(points)):
        if np.hypot(*(points[j] - last)) >= chord_m:
            anchors.append(j)
            last = points[j]
    chords = np.diff(points[anchors], axis=0)
    if len(chords) == 0:
        return np.zeros(0)
    return np.unwrap(np.concatenate([[0.0], np.arctan2(chords[:, 1], chords[:, 0])]))[1:]


def outward_excursions(plan_xy_ego: np.ndarray, directions: np.ndarray, dt_s: float,
                       within_s: float = 2.0) -> np.ndarray:
    """Float ``[N]`` metres: largest lateral excursion opposite to the turn in the plan's first ``within_s``;
    ``plan_xy_ego [N, T, 2]`` in the ego frame, ``directions [N]`` from :func:`turn_directions` (NaN where
    NO_TURN)."""
    plan = np.asarray(plan_xy_ego, dtype=float)
    directions = np.asarray(directions)
    k = max(1, min(plan.shape[1], int(round(within_s / dt_s))))
    outward = -directions[:, None] * plan[:, :k, 1]  # > 0 where the plan is on the side away from the turn
    excursion = np.maximum(outward.max(axis=1), 0.0)
    return np.where(directions != NO_TURN, excursion, np.nan)


def turn_bulge_summary(excursions_m: np.ndarray, directions: np.ndarray) -> dict[str, float]:
    """Per direction: frame count, mean, 95th percentile and maximum bulge (m); NaN statistics when no frame."""
    out: dict[str, float] = {}
    for name, sign in (("left", LEFT), ("right", RIGHT)):
        values = np.asarray(excursions_m)[np.asarray(directions) == sign]
        values = values[np.isfinite(values)]
        out[f"{name}_turn_frames"] = float(len(values))
        for stat, fn in (("mean", np.mean), ("p95", lambda v: np.percentile(v, 95)), ("max", np.max)):
            out[f"{name}_turn_bulge_{stat}_m"] = float(fn(values)) if len(values) else float("nan")
    return out


def expert_futures(x_m: np.ndarray, y_m: np.ndarray, yaw_rad: np.ndarray, horizon: int,
                   frames: np.ndarray | None = None) -> np.ndarray:
    """The expert's own future ``[N, horizon, 2]`` in the ego frame of each frame of a logged track ``[L]``
    (frames without a full horizon are left out: pass ``frames`` to choose, default every full one)."""
    x_m, y_m, yaw_rad = (np.asarray(v, dtype=float) for v in (x_m, y_m, yaw_rad))
    if frames is None:
        frames = np.arange(max(0, len(x_m) - horizon))
    frames = np.asarray(frames, dtype=int)
    index = frames[:, None] + np.arange(1, horizon + 1)[None, :]  # [N, horizon]
    dx, dy = x_m[index] - x_m[frames, None], y_m[index] - y_m[frames, None]
    c, s = np.cos(yaw_rad[frames])[:, None], np.sin(yaw_rad[frames])[:, None]
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def turn_bulge_metrics(pred: np.ndarray, expert: np.ndarray, dt_s: float, within_s: float = 2.0) -> dict[str, float]:
    """:func:`turn_bulge_summary` of plans ``pred [N, T, >=2]`` on the turn frames of their expert futures
    ``expert [N, T, >=2]`` (both ego frame; the open-loop evaluation's ``pred`` / ``expert`` arrays), plus the
    expert's own bulge on the same frames (``expert_*`` keys)."""
    pred, expert = np.asarray(pred, dtype=float), np.asarray(expert, dtype=float)
    directions = turn_directions(expert[..., :2])
    out = turn_bulge_summary(outward_excursions(pred[..., :2], directions, dt_s, within_s), directions)
    expert_out = turn_bulge_summary(outward_excursions(expert[..., :2], directions, dt_s, within_s), directions)
    out.update({f"expert_{k}": v for k, v in expert_out.items() if "frames" not in k})
    return out
