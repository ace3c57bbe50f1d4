"""Ground-floor geometry of vtt_ros: one definition of every frame transform, box, polyline and road query.

ROS-free and dependency-free (numpy only; it imports nothing else from vtt_ros), so every layer above it (bev,
planning, metrics, sim, control, the harness) uses the same maths. Conventions, once for all:

- Frames (REP 103 / 105): ``map`` is the fixed world frame; the ego frame is ``base_link`` at the rear axle, x
  forward, y left, yaw counter-clockwise from the map x axis. A *pose* is any object with ``x_m``, ``y_m``,
  ``yaw_rad`` (``EgoState``, ``EgoPose``) or the three numbers.
- Pixels: (col, row) = OpenCV (u, v); row 0 is the far end ahead of the ego, col 0 its far left. The raster
  geometry is any object with ``resolution_m``, ``ego_row``, ``ego_col`` of the BEV pixels (``BevConfig``,
  ``EgoGrid``). ``GridGeometry`` cells use pixel-edge coordinates (+0.5 px) and keep their own maths.
- Boxes: ``[..., 5]`` = (centre x, centre y, yaw, length, width), metres / rad; corners ``[..., 4, 2]``
  counter-clockwise starting front-left.
- Polylines: ``[N, 2]`` metres; arc lengths ``s`` in metres from the first point.

Modules: :mod:`.frames` (map <-> ego <-> pixel), :mod:`.boxes` (corners, footprints, separating-axis overlap),
:mod:`.polylines` (arc length, the one point-to-segment projection, crossings), :mod:`.road` (point-in-polygon,
on-road test, lane speed limits, stop-line directions).
"""

from vtt_ros.geometry.boxes import box_corners, boxes_corners, boxes_overlap, footprint_boxes, footprint_points
from vtt_ros.geometry.frames import ego_to_pixel, ego_to_world, pixel_to_ego, poses_to_frames, world_to_ego, wrap_angle
from vtt_ros.geometry.polylines import (
                                     arc_lengths,
                                     crossing_arc,
                                     dedupe,
                                     point_at,
                                     point_segment_components,
                                     point_segment_distance,
                                     point_segment_offsets,
                                     project,
                                     segment_projections,
                                     segments_cross,
)
from vtt_ros.geometry.road import LaneSurface, lane_speed_limits, on_road, points_in_polygon, stop_line_directions

__all__ = [
    "LaneSurface", "arc_lengths", "box_corners", "boxes_corners", "boxes_overlap", "crossing_arc", "dedupe",
    "ego_to_pixel", "ego_to_world", "footprint_boxes", "footprint_points", "lane_speed_limits", "on_road",
    "pixel_to_ego", "point_at", "point_segment_components", "point_segment_distance", "point_segment_offsets",
    "points_in_polygon", "poses_to_frames", "project", "segment_projections", "segments_cross",
    "stop_line_directions", "world_to_ego", "wrap_angle",
]
