"""Ego-centric BEV rasterizer (ROS-free): map + objects + ego + route -> ``uint8 [C, H, W]``.

Channel values (all 0 = empty):

- ``drivable_area``: 255 inside lanes (centerline swept by lane width) and drivable polygons.
- ``centerlines``: lane direction relative to the ego heading, encoded ``1 + 254 * (rel + pi) / 2pi``
  quantised to 10 degree bins (128 = same direction as the ego, 1 / 255 = opposite).
- ``boundaries``: 255.
- ``stop_lines``: by light state: red 255, yellow 170, green 85, unknown or unsignalised 40.
- ``crosswalks``: 255.
- ``speed_limits`` (only with ``BevConfig.speed_limit_channel``): each lane swept by its width like
  ``drivable_area``, value ``max(1, round(255 * min(limit, speed_limit_max_mps) / speed_limit_max_mps))``
  (so 255 = the cap or more, e.g. an infinite limit; 0 = no lane, or a lane whose limit is NaN or <= 0);
  where lanes overlap the higher limit wins. Decode: ``limit_mps ~= value / 255 * speed_limit_max_mps``.
- ``obstacles_t-<age>s``: 255 inside object boxes observed ``age`` seconds ago, drawn at their map pose then.
- ``ego``: 255 inside the ego box.
- ``goal``: 255 in low-definition blocks where the route leaves the view (or ends inside it).

Drawing uses OpenCV with anti-aliasing off and 1/8 px fixed point. OpenCV's fill rule paints a pixel whose
centre is inside a shape and may add the pixels touching its right / bottom edge, so geometry is exact to 1 px.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from vtt_ros.bev import geometry as geo
from vtt_ros.bev.config import SPEED_LIMIT_CHANNEL, BevConfig
from vtt_ros.geometry import box_corners, boxes_corners, ego_to_pixel, wrap_angle
from vtt_ros.scene import EgoState, LaneMap, LightState, ObjectsFrame, Route, TrafficLightsFrame

STOP_LINE_VALUES = {LightState.RED: 255, LightState.YELLOW: 170, LightState.GREEN: 85, LightState.UNKNOWN: 40}
HEADING_BINS = 36
SEGMENT_CELL_M = 25.0  # cell of PreparedMap.segments_at's grid
_SHIFT = geo.SUBPIXEL_BITS


@dataclass
class BevScene:
    """Everything one raster is drawn from; ``object_frames`` has one entry per history age (None = missing)."""

    ego: EgoState
    lane_map: PreparedMap
    route: Route | None = None
    lights: TrafficLightsFrame | None = None
    object_frames: list[ObjectsFrame | None] | None = None

    def input_stamps_ns(self) -> dict[str, int]:
        """The stamps of the stamped inputs drawn: ``perception`` (the current-time object frame) and
        ``lights``; a stream drawn from no frame is absent. The planner checks its plan against these frames."""
        stamps = {}
        if self.object_frames and self.object_frames[0] is not None:
            stamps["perception"] = self.object_frames[0].stamp_ns
        if self.lights is not None:
            stamps["lights"] = self.lights.stamp_ns
        return stamps


class PreparedMap:
    """A LaneMap flattened into arrays once, so that each frame is a few vectorised transforms."""

    def __init__(self, lane_map: LaneMap) -> None:
        self.lane_map = lane_map
        lanes = [lane for lane in lane_map.lanes if len(lane.centerline) >= 2]
        seg_start = [lane.centerline[:-1] for lane in lanes]
        seg_end = [lane.centerline[1:] for lane in lanes]
        self.seg_start = np.concatenate(seg_start) if lanes else np.zeros((0, 2))
        self.seg_end = np.concatenate(seg_end) if lanes else np.zeros((0, 2))
        delta = self.seg_end - self.seg_start
        self.seg_heading = np.arctan2(delta[:, 1], delta[:, 0])
        self.seg_half_len = 0.5 * np.hypot(delta[:, 0], delta[:, 1])
        self.seg_width = np.concatenate([np.full(len(lane.centerline) - 1, lane.width_m) for lane in lanes]) \
            if lanes else np.zeros(0)
        self.seg_speed_limit = np.concatenate([np.full(len(lane.centerline) - 1, lane.speed_limit_mps, dtype=float)
                                               for lane in lanes]) if lanes else np.zeros(0)
        self.boundaries = [line.points for line in lane_map.boundaries if len(line.points) >= 2]
        self.drivable = [poly.ring for poly in lane_map.drivable_areas]
        self.crosswalks = [poly.ring for poly in lane_map.crosswalks]
        self.stop_lines = lane_map.stop_lines
        self._boxes = {name: _bboxes(getattr(self, name)) for name in ("boundaries", "drivable", "crosswalks")}
        self._cells: dict[tuple[int, int], np.ndarray] | None = None  # segments_at's grid, built on first use
        self._cells_margin_m = 0.0

    def segments_at(self, x_m: float, y_m: float, margin_m: float) -> np.ndarray:
        """Indices (ascending) of the lane segments whose bounding box, grown by half the lane width + ``margin_m``,
        may hold the point: every segment within that distance of it. A grid of :data:`SEGMENT_CELL_M` cells,
        built once per map, so that a lookup does not touch every segment of a city map."""
        if self._cells is None or self._cells_margin_m != margin_m:
            self._cells, self._cells_margin_m = _segment_cells(self, margin_m), margin_m
        key = (int(np.floor(x_m / SEGMENT_CELL_M)), int(np.floor(y_m / SEGMENT_CELL_M)))
        return self._cells.get(key, np.zeros(0, dtype=np.int64))

    def visible(self, name: str, ego: EgoState, radius_m: float) -> list[np.ndarray]:
        """Polylines / rings of one kind whose bounding box intersects the square of ``radius_m`` round the ego."""
        boxes = self._boxes[name]
        if len(boxes) == 0:
            return []
        keep = ((boxes[:, 0] <= ego.x_m + radius_m) & (boxes[:, 2] >= ego.x_m - radius_m)
                & (boxes[:, 1] <= ego.y_m + radius_m) & (boxes[:, 3] >= ego.y_m - radius_m))
        items = getattr(self, name)
        return [items[i] for i in np.flatnonzero(keep)]


def _segment_cells(pm: PreparedMap, margin_m: float) -> dict[tuple[int, int], np.ndarray]:
    """Grid cell -> indices of the segments whose grown bounding box overlaps it."""
    grow = 0.5 * pm.seg_width + margin_m
    lo = np.floor((np.minimum(pm.seg_start, pm.seg_end) - grow[:, None]) / SEGMENT_CELL_M).astype(np.int64)
    hi = np.floor((np.maximum(pm.seg_start, pm.seg_end) + grow[:, None]) / SEGMENT_CELL_M).astype(np.int64)
    cells: dict[tuple[int, int], list[int]] = {}
    for k, (x0, y0, x1, y1) in enumerate(np.hstack([lo, hi]).tolist()):
        for i in range(x0, x1 + 1):
            for j in range(y0, y1 + 1):
                cells.setdefault((i, j), []).append(k)
    return {key: np.array(value, dtype=np.int64) for key, value in cells.items()}


def _bboxes(items: list[np.ndarray]) -> np.ndarray:
    if not items:
        return np.zeros((0, 4))
    return np.array([[*pts.min(axis=0), *pts.max(axis=0)] for pts in items])


class BevRasterizer:
    """Draws a :class:`BevScene` into the channels of :class:`BevConfig`."""

    def __init__(self, cfg: BevConfig) -> None:
        self.cfg = cfg
        self.radius_m = geo.view_radius_m(cfg)
        self._index = {name: i for i, name in enumerate(cfg.channel_names)}
        self._obstacle_channels = [i for i, name in enumerate(cfg.channel_names) if name.startswith("obstacles")]

    def rasterize(self, scene: BevScene) -> np.ndarray:
        """Return the raster ``uint8 [C, H, W]`` for one scene."""
        cfg = self.cfg
        raster = np.zeros((cfg.num_channels, cfg.height_px, cfg.width_px), dtype=np.uint8)
        ch = self._index
        limits = raster[ch[SPEED_LIMIT_CHANNEL]] if SPEED_LIMIT_CHANNEL in ch else None
        self._draw_lanes(raster[ch["drivable_area"]], raster[ch["centerlines"]], scene, limits)
        self._fill_rings(raster[ch["drivable_area"]], scene.lane_map.visible("drivable", scene.ego, self.radius_m),
                         scene.ego)
        self._draw_lines(raster[ch["boundaries"]], scene.lane_map.visible("boundaries", scene.ego, self.radius_m),
                         scene.ego)
        self._draw_stop_lines(raster[ch["stop_lines"]], scene)
        self._fill_rings(raster[ch["crosswalks"]], scene.lane_map.visible("crosswalks", scene.ego, self.radius_m),
                         scene.ego)
        frames = scene.object_frames or []
        for channel, frame in zip(self._obstacle_channels, frames, strict=False):
            if frame is not None:
                self.draw_objects(raster[channel], frame, scene.ego)
        self._draw_ego(raster[ch["ego"]])
        if scene.route is not None:
            self._draw_goal(raster[ch["goal"]], scene.route, scene.ego)
        return raster

    # -- static map ---------------------------------------------------------------------------------------
    def _draw_lanes(self, drivable: np.ndarray, centerlines: np.ndarray, scene: BevScene,
                    limits: np.ndarray | None = None) -> None:
        pm, ego = scene.lane_map, scene.ego
        if len(pm.seg_start) == 0:
            return
        mid = 0.5 * (pm.seg_start + pm.seg_end)
        near = np.hypot(mid[:, 0] - ego.x_m, mid[:, 1] - ego.y_m) <= self.radius_m + pm.seg_half_len
        if not near.any():
            return
        start = geo.to_fixed_point(geo.world_to_pixel(pm.seg_start[near], ego, self.cfg))
        end = geo.to_fixed_point(geo.world_to_pixel(pm.seg_end[near], ego, self.cfg))
        segments = np.stack([start, end], axis=1)  # [S, 2 points, (col, row)]
        width_px = np.maximum(1, np.round(pm.seg_width[near] / self.cfg.resolution_m)).astype(int)
        for width in np.unique(width_px):
            sel = segments[width_px == width]
            cv2.polylines(drivable, list(sel), False, 255, thickness=int(width), lineType=cv2.LINE_8,
                          shift=_SHIFT)
        rel = np.mod(pm.seg_heading[near] - ego.yaw_rad + np.pi, 2 * np.pi)  # 0..2pi, pi = same direction
        bins = np.minimum((rel / (2 * np.pi) * HEADING_BINS).astype(int), HEADING_BINS - 1)
        for b in np.unique(bins):
            value = int(round(1 + 254 * (b + 0.5) / HEADING_BINS))
            cv2.polylines(centerlines, list(segments[bins == b]), False, value, thickness=1,
                          lineType=cv2.LINE_8, shift=_SHIFT)
        if limits is not None:
            self._draw_speed_limits(limits, segments, width_px, pm.seg_speed_limit[near])

    def _draw_speed_limits(self, channel: np.ndarray, segments: np.ndarray, width_px: np.ndarray,
                           limit_mps: np.ndarray) -> None:
        """Lane segments swept by their width, valued by their limit (module docstring); ascending values, so
        that the higher limit wins where lanes overlap."""
        values = speed_limit_values(limit_mps, self.cfg.speed_limit_max_mps)
        for value in np.unique(values[values > 0]):
            for width in np.unique(width_px[values == value]):
                sel = segments[(values == value) & (width_px == width)]
                cv2.polylines(channel, list(sel), False, int(value), thickness=int(width), lineType=cv2.LINE_8,
                              shift=_SHIFT)

    def _fill_rings(self, channel: np.ndarray, rings: list[np.ndarray], ego: EgoState) -> None:
        # One fillPoly call per ring: a single call with several rings fills them with the even-odd rule,
        # so overlapping polygons would cancel out.
        for pts in self._fixed_point_polylines(rings, ego):
            cv2.fillPoly(channel, [pts], 255, lineType=cv2.LINE_8, shift=_SHIFT)

    def _draw_lines(self, channel: np.ndarray, lines: list[np.ndarray], ego: EgoState) -> None:
        if lines:
            cv2.polylines(channel, self._fixed_point_polylines(lines, ego), False, 255, thickness=1,
                          lineType=cv2.LINE_8, shift=_SHIFT)

    def _fixed_point_polylines(self, lines: list[np.ndarray], ego: EgoState) -> list[np.ndarray]:
        """Map polylines -> OpenCV fixed-point pixel polylines, all points transformed in one call (the same
        arithmetic per point as one call per line, so bit-identical; ~80 small calls per frame cost more)."""
        if not lines:
            return []
        pts = geo.to_fixed_point(geo.world_to_pixel(np.concatenate(lines), ego, self.cfg))
        return np.split(pts, np.cumsum([len(line) for line in lines])[:-1])

    def _draw_stop_lines(self, channel: np.ndarray, scene: BevScene) -> None:
        thickness = max(1, int(round(0.6 / self.cfg.resolution_m)))
        for stop in scene.lane_map.stop_lines:
            center = stop.center
            if np.hypot(center[0] - scene.ego.x_m, center[1] - scene.ego.y_m) > self.radius_m:
                continue
            state = scene.lights.state_of(stop.stop_line_id) if (scene.lights and stop.signalised) \
                else LightState.UNKNOWN
            pts = geo.to_fixed_point(geo.world_to_pixel(stop.points, scene.ego, self.cfg))
            cv2.polylines(channel, [pts], False, STOP_LINE_VALUES[state], thickness=thickness,
                          lineType=cv2.LINE_8, shift=_SHIFT)

    # -- dynamic ------------------------------------------------------------------------------------------
    def draw_objects(self, channel: np.ndarray, frame: ObjectsFrame, ego: EgoState) -> None:
        """Fill the boxes of ``frame`` (map frame) into ``channel`` ``uint8 [H, W]`` as seen from ``ego``."""
        if not frame.objects:
            return
        # [N, 5] x, y, yaw, length, width -> all corners transformed at once; only the fill is per object
        boxes = np.array([(o.x_m, o.y_m, o.yaw_rad, o.length_m, o.width_m) for o in frame.objects])
        reach = self.radius_m + 0.5 * np.hypot(boxes[:, 3], boxes[:, 4])
        boxes = boxes[np.hypot(boxes[:, 0] - ego.x_m, boxes[:, 1] - ego.y_m) <= reach]
        if len(boxes) == 0:
            return
        corners = boxes_corners(boxes)  # [N, 4, 2]
        pts = geo.to_fixed_point(geo.world_to_pixel(corners.reshape(-1, 2), ego, self.cfg)).reshape(-1, 4, 2)
        for poly in pts:
            cv2.fillConvexPoly(channel, poly, 255, lineType=cv2.LINE_8, shift=_SHIFT)

    def _draw_ego(self, channel: np.ndarray) -> None:
        v = self.cfg.vehicle
        corners = box_corners(v.center_offset_m, 0.0, 0.0, v.length_m, v.width_m)
        pts = geo.to_fixed_point(ego_to_pixel(corners, self.cfg))
        cv2.fillConvexPoly(channel, pts, 255, lineType=cv2.LINE_8, shift=_SHIFT)

    def _draw_goal(self, channel: np.ndarray, route: Route, ego: EgoState) -> None:
        target = goal_pixel(route, ego, self.cfg)
        if target is None:
            return
        block, dilate = self.cfg.goal_block_px, self.cfg.goal_dilate_blocks
        col_block, row_block = int(target[0] // block), int(target[1] // block)
        r0, r1 = max(0, (row_block - dilate) * block), min(self.cfg.height_px, (row_block + dilate + 1) * block)
        c0, c1 = max(0, (col_block - dilate) * block), min(self.cfg.width_px, (col_block + dilate + 1) * block)
        channel[r0:r1, c0:c1] = 255


def speed_limit_values(limit_mps: np.ndarray, max_mps: float) -> np.ndarray:
    """uint8 channel values of lane limits (m/s): 1..255 on the ``max_mps`` scale, 0 for NaN or <= 0."""
    limit = np.asarray(limit_mps, dtype=float)
    valid = np.isfinite(limit) & (limit > 0) | np.isposinf(limit)
    scaled = np.round(255.0 * np.minimum(np.where(valid, limit, 0.0), max_mps) / max_mps)
    return np.where(valid, np.clip(scaled, 1, 255), 0).astype(np.uint8)


def goal_pixel(route: Route, ego: EgoState, cfg: BevConfig) -> np.ndarray | None:
    """Where the car is heading, as a pixel (col, row) inside the raster, or None for an empty route.

    From the route point nearest the ego (preferring segments that point the ego's way), follow the route
    forward: the goal is where it first leaves the raster, or its end if it ends inside.
    """
    pts = route.points
    if len(pts) == 0:
        return None
    pix = geo.world_to_pixel(pts, ego, cfg)
    if len(pts) == 1:
        return _clip_to_raster(np.array([cfg.ego_col, cfg.ego_row], float), pix[0], cfg)
    start_idx, start_pix = _nearest_on_route(pts, ego, cfg)
    ahead = np.vstack([start_pix[None], pix[start_idx + 1:]])
    if not geo.inside_raster(ahead[:1], cfg)[0]:
        # The route is out of view: head for the border in its direction.
        return _clip_to_raster(np.array([cfg.ego_col, cfg.ego_row], float), ahead[0], cfg)
    outside = np.flatnonzero(~geo.inside_raster(ahead, cfg))
    if len(outside) == 0:
        return ahead[-1]
    k = outside[0]
    return _clip_to_raster(ahead[k - 1], ahead[k], cfg)


def _nearest_on_route(pts: np.ndarray, ego: EgoState, cfg: BevConfig) -> tuple[int, np.ndarray]:
    a, b = pts[:-1], pts[1:]
    ab = b - a
    length_sq = np.maximum((ab ** 2).sum(axis=1), 1e-12)
    t = np.clip(((np.array([ego.x_m, ego.y_m]) - a) * ab).sum(axis=1) / length_sq, 0.0, 1.0)
    proj = a + t[:, None] * ab
    dist = np.hypot(proj[:, 0] - ego.x_m, proj[:, 1] - ego.y_m)
    heading_gap = np.abs(wrap_angle(np.arctan2(ab[:, 1], ab[:, 0]) - ego.yaw_rad))
    cost = dist + np.where(heading_gap > np.pi / 2, 10.0, 0.0)  # a lane going the other way costs 10 m
    i = int(np.argmin(cost))
    return i, geo.world_to_pixel(proj[i:i + 1], ego, cfg)[0]


def _clip_to_raster(inside_pt: np.ndarray, outside_pt: np.ndarray, cfg: BevConfig) -> np.ndarray:
    """The point where the segment inside -> outside crosses the raster border (Liang-Barsky)."""
    lo = np.array([0.0, 0.0])
    hi = np.array([cfg.width_px - 1.0, cfg.height_px - 1.0])
    d = outside_pt - inside_pt
    t_exit = 1.0
    for axis in range(2):
        if d[axis] > 1e-12:
            t_exit = min(t_exit, (hi[axis] - inside_pt[axis]) / d[axis])
        elif d[axis] < -1e-12:
            t_exit = min(t_exit, (lo[axis] - inside_pt[axis]) / d[axis])
    return np.clip(inside_pt + max(t_exit, 0.0) * d, lo, hi)
