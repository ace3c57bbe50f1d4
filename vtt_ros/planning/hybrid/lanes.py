"""Lane graph derived from a ``LaneMap`` by geometry: successors (end near start, heading continuous) and
neighbours (parallel lanes about one lane width to the side, same direction). Map frame, metres."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vtt_ros.geometry import arc_lengths, dedupe, point_at, segment_projections, wrap_angle
from vtt_ros.scene import Lane, LaneMap


@dataclass(frozen=True)
class LaneGraphConfig:
    """Tolerances of the geometric lane graph."""

    connect_m: float = 2.0  # a lane's start this close to another's end continues it
    connect_heading_rad: float = 0.7  # ... with at most this heading jump
    neighbour_heading_rad: float = 0.35  # a neighbour runs this parallel
    neighbour_gap_tolerance: float = 0.35  # |lateral gap - mean width| <= this fraction of the mean width
    locate_heading_rad: float = math.pi / 4  # an agent is in a lane only when heading within this of it


@dataclass(frozen=True)
class LanePosition:
    """Where a pose sits on a lane: lane index, arc length ``s_m``, signed lateral offset (left +), m."""

    index: int
    s_m: float
    lateral_m: float


class LaneGraph:
    """Lanes of a map with usable centerlines (>= 2 distinct points) and their geometric successors."""

    def __init__(self, lane_map: LaneMap | None, cfg: LaneGraphConfig | None = None) -> None:
        self.cfg = cfg or LaneGraphConfig()
        lanes = [] if lane_map is None else lane_map.lanes
        self.lanes: list[Lane] = []
        self.lines: list[np.ndarray] = []
        for lane in lanes:
            line = dedupe(lane.centerline, 1e-3)
            if len(line) >= 2:
                self.lanes.append(lane)
                self.lines.append(line)
        self.arcs = [arc_lengths(line) for line in self.lines]
        self.index_of = {lane.lane_id: k for k, lane in enumerate(self.lanes)}
        self.successors = self._successors()
        self._segments()

    def __len__(self) -> int:
        return len(self.lanes)

    def _successors(self) -> list[list[int]]:
        if not self.lines:
            return []
        starts = np.array([line[0] for line in self.lines])
        start_heading = np.array([_heading(line[1] - line[0]) for line in self.lines])
        out = []
        for k, line in enumerate(self.lines):
            gap = np.hypot(*(starts - line[-1]).T)
            turn = np.abs(wrap_angle(start_heading - _heading(line[-1] - line[-2])))
            ok = (gap <= self.cfg.connect_m) & (turn <= self.cfg.connect_heading_rad)
            ok[k] = False
            out.append([int(j) for j in np.flatnonzero(ok)])
        return out

    def _segments(self) -> None:
        """All lane segments as flat arrays (vectorised queries over the whole map)."""
        if not self.lines:
            z = np.zeros((0, 2))
            self.seg_start, self.seg_end, self.seg_lane = z, z, np.zeros(0, dtype=int)
            self.seg_s0, self.seg_heading, self.seg_half_width = np.zeros(0), np.zeros(0), np.zeros(0)
            self.seg_speed_limit = np.zeros(0)
            return
        self.seg_start = np.concatenate([line[:-1] for line in self.lines])
        self.seg_end = np.concatenate([line[1:] for line in self.lines])
        self.seg_lane = np.concatenate([np.full(len(line) - 1, k) for k, line in enumerate(self.lines)])
        self.seg_s0 = np.concatenate([arc[:-1] for arc in self.arcs])
        d = self.seg_end - self.seg_start
        self.seg_heading = np.arctan2(d[:, 1], d[:, 0])
        self.seg_half_width = 0.5 * np.array([self.lanes[k].width_m for k in self.seg_lane])
        self.seg_speed_limit = np.array([self.lanes[k].speed_limit_mps for k in self.seg_lane], dtype=np.float64)

    def _project(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Points ``[Q, 2]`` on every segment: (arc length on its lane, distance, signed lateral), each ``[Q, S]``."""
        seg = self.seg_end - self.seg_start
        length = np.maximum(np.hypot(seg[:, 0], seg[:, 1]), 1e-12)
        rx = xy[:, 0:1] - self.seg_start[None, :, 0]
        ry = xy[:, 1:2] - self.seg_start[None, :, 1]
        along = (rx * seg[:, 0] + ry * seg[:, 1]) / length
        lateral = (seg[:, 0] * ry - seg[:, 1] * rx) / length  # left of the segment +
        frac = np.clip(along / length, 0.0, 1.0)
        gx, gy = rx - frac * seg[:, 0], ry - frac * seg[:, 1]
        return self.seg_s0 + frac * length, np.sqrt(gx * gx + gy * gy), lateral

    def locate_many(self, xy: np.ndarray, yaw_rad: np.ndarray,
                    max_lateral_m: float | None = None) -> list[LanePosition | None]:
        """:meth:`locate` for points ``[Q, 2]`` with headings ``[Q]`` at once."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if not len(self) or not len(xy):
            return [None] * len(xy)
        s, dist, lateral = self._project(xy)
        dyaw = np.abs(wrap_angle(np.asarray(yaw_rad, dtype=np.float64).reshape(-1, 1) - self.seg_heading[None]))
        reach = self.seg_half_width[None] if max_lateral_m is None else max_lateral_m
        cost = dist / np.maximum(self.seg_half_width[None], 0.1) + dyaw
        cost = np.where((dist <= reach) & (dyaw <= self.cfg.locate_heading_rad), cost, np.inf)
        best = np.argmin(cost, axis=1)
        rows = np.arange(len(xy))
        return [LanePosition(int(self.seg_lane[b]), float(s[q, b]), float(lateral[q, b]))
                if np.isfinite(cost[q, b]) else None for q, b in zip(rows, best, strict=True)]

    def locate(self, xy: np.ndarray, yaw_rad: float, max_lateral_m: float | None = None) -> LanePosition | None:
        """The best-fitting lane of a pose (map): within half its width (or ``max_lateral_m``) of the centerline and
        heading within ``locate_heading_rad``; the lowest lateral-plus-heading cost wins. None when no lane fits."""
        return self.locate_many(np.asarray(xy).reshape(1, 2), np.array([yaw_rad]), max_lateral_m)[0]

    def neighbours(self, index: int, s_m: float) -> dict[str, int]:
        """Parallel same-direction lanes beside lane ``index`` at arc ``s_m``: {'left': k, 'right': k} (if any)."""
        xy, heading = point_at(self.lines[index], np.array([s_m]))
        _, dist, lateral = self._project(xy)
        parallel = np.abs(wrap_angle(self.seg_heading - heading[0])) <= self.cfg.neighbour_heading_rad
        width = 0.5 * (self.seg_half_width * 2 + self.lanes[index].width_m)
        # distance to the segment (not its line) so that a lane ending before s_m is no neighbour
        miss = np.where(parallel & (self.seg_lane != index), np.abs(dist[0] - width), np.inf)
        ok = miss <= self.cfg.neighbour_gap_tolerance * width
        out: dict[str, tuple[float, int]] = {}
        for j in np.flatnonzero(ok):
            side = "left" if lateral[0, j] < 0 else "right"  # the query point is right of a left neighbour
            k = int(self.seg_lane[j])
            if side not in out or miss[j] < out[side][0]:
                out[side] = (float(miss[j]), k)
        return {side: k for side, (_, k) in sorted(out.items())}

    def path(self, index: int, s_m: float, length_m: float, route: np.ndarray | None = None) -> np.ndarray:
        """Centerline ``[M, 2]`` from arc ``s_m`` on lane ``index`` on through successors for ``length_m``.

        At a fork the successor nearest the ``route`` polyline is taken (without a route the straightest); after
        the last lane the path goes straight on (:func:`point_at` extends it).
        """
        arc = self.arcs[index]
        pts = [point_at(self.lines[index], np.array([s_m]))[0], self.lines[index][arc > s_m]]
        covered, k, seen = arc[-1] - s_m, index, {index}
        while covered < length_m:
            nxt = [j for j in self.successors[k] if j not in seen]
            if not nxt:
                break
            k = self._pick(k, nxt, route)
            seen.add(k)
            pts.append(self.lines[k][1:])
            covered += self.arcs[k][-1]
        return dedupe(np.vstack(pts), 1e-3)

    def _pick(self, k: int, options: list[int], route: np.ndarray | None) -> int:
        if route is not None and len(route) >= 2:
            cost = [float(np.mean(_distances(self.lines[j][: min(len(self.lines[j]), 6)], route))) for j in options]
        else:
            end = _heading(self.lines[k][-1] - self.lines[k][-2])
            cost = [abs(float(wrap_angle(_heading(self.lines[j][1] - self.lines[j][0]) - end))) for j in options]
        return options[int(np.argmin(cost))]


def _distances(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance ``[P]`` (m) of each point to a polyline."""
    return segment_projections(points, line)[1].min(axis=1)


def _heading(d: np.ndarray) -> float:
    return math.atan2(float(d[1]), float(d[0]))
