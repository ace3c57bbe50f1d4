"""``/planning/route`` (nav_msgs/Path in ``map``) <-> :class:`vtt_ros.scene.Route`."""

from __future__ import annotations

from typing import Any

import numpy as np

from msg_adapters.common import AdapterError, check_frame, make_header, make_pose, stamp_to_ns
from msg_adapters.factory import MessageFactory
from vtt_ros.scene import Route
from vtt_ros.topics import ROUTE


def route_from_path(msg: Any, expected_frame: str | None = "map") -> Route:
    """Convert a Path to a Route; non-finite poses are an error, an empty path is an error."""
    check_frame(msg.header, expected_frame, ROUTE.name)
    xy = np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses], dtype=np.float64).reshape(-1, 2)
    if len(xy) == 0:
        raise AdapterError("/planning/route: path has no poses")
    if not np.all(np.isfinite(xy)):
        raise AdapterError("/planning/route: path contains NaN or infinite positions")
    return Route(stamp_ns=stamp_to_ns(msg.header.stamp), points=xy)


def route_to_path(route: Route, factory: MessageFactory, frame_id: str = "map") -> Any:
    """Convert a Route to a Path; each pose's yaw points to the next waypoint."""
    header = make_header(factory, route.stamp_ns, frame_id)
    xy = route.points
    delta = np.diff(xy, axis=0, append=xy[-1:] + (xy[-1:] - xy[-2:-1] if len(xy) > 1 else 1.0))
    yaws = np.arctan2(delta[:, 1], delta[:, 0])
    poses = [factory.new("geometry_msgs/msg/PoseStamped", header=header,
                         pose=make_pose(factory, x, y, yaw)) for (x, y), yaw in zip(xy, yaws, strict=True)]
    return factory.new("nav_msgs/msg/Path", header=header, poses=poses)
