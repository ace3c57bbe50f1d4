"""Ego-aligned cost grids -> nav_msgs/OccupancyGrid (values 0..100, -1 unknown), and back.

The grid overlays correctly in RViz / Foxglove in the ``map`` frame: ``info.origin`` is the pose of the corner
of cell (0, 0), rotated by the ego yaw (see :mod:`vtt_ros.bev.costmap`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from msg_adapters.common import AdapterError, make_header, make_pose, stamp_to_ns, yaw_from_quaternion
from msg_adapters.factory import MessageFactory
from vtt_ros.bev.costmap import EgoGrid, bev_to_grid

MAX_CELLS = 4096 * 4096


def grid_to_occupancy(values_bev: np.ndarray, grid: EgoGrid, stamp_ns: int, factory: MessageFactory,
                      frame_id: str = "map") -> Any:
    """int8 ``[H, W]`` in BEV layout (already 0..100 / -1) -> OccupancyGrid in ``frame_id``."""
    if values_bev.dtype != np.int8 or values_bev.shape != (grid.height_px, grid.width_px):
        raise AdapterError(f"occupancy values must be int8 {grid.height_px}x{grid.width_px}, got "
                           f"{values_bev.dtype} {values_bev.shape}")
    data = bev_to_grid(values_bev)  # [W, H]: rows along grid y, columns along grid x
    ox, oy, yaw = grid.origin_pose()
    header = make_header(factory, stamp_ns, frame_id)
    info = factory.new("nav_msgs/msg/MapMetaData", map_load_time=header.stamp, resolution=float(grid.resolution_m),
                       width=int(data.shape[1]), height=int(data.shape[0]), origin=make_pose(factory, ox, oy, yaw))
    return factory.new("nav_msgs/msg/OccupancyGrid", header=header, info=info, data=data.reshape(-1))


def occupancy_to_array(msg: Any) -> tuple[int, np.ndarray, tuple[float, float, float], float]:
    """OccupancyGrid -> (stamp_ns, int8 ``[height, width]`` grid layout, origin (x, y, yaw), resolution)."""
    width, height = int(msg.info.width), int(msg.info.height)
    if width * height > MAX_CELLS:
        raise AdapterError(f"occupancy grid {width}x{height} is implausibly large")
    data = np.asarray(msg.data, dtype=np.int8)
    if data.size != width * height:
        raise AdapterError(f"occupancy grid has {data.size} cells, expected {width * height}")
    o = msg.info.origin
    origin = (float(o.position.x), float(o.position.y), yaw_from_quaternion(o.orientation))
    resolution_m = float(np.float32(msg.info.resolution))  # float32 on the wire, whatever the flavour holds
    return stamp_to_ns(msg.header.stamp), data.reshape(height, width), origin, resolution_m
