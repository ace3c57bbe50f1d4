"""``/perception/objects`` (visualization_msgs/MarkerArray of CUBEs) <-> :class:`vtt_ros.scene.ObjectsFrame`.

One CUBE per tracked object: ``id`` = track id, ``ns`` = class, ``pose`` = box centre in ``map``,
``scale`` = (length, width, height) in metres, header stamp = observation time. ``text`` may carry
``speed_mps=<v>``. DELETE / DELETEALL markers (used to clear RViz) are ignored: each message is a full snapshot.
"""

from __future__ import annotations

import math
from typing import Any

from msg_adapters.common import (
    AdapterError,
    check_frame,
    color,
    make_header,
    make_pose,
    parse_key_values,
    stamp_to_ns,
    yaw_from_quaternion,
)
from msg_adapters.factory import MessageFactory
from msg_adapters.map_markers import ADD, DELETEALL
from vtt_ros.scene import ObjectsFrame, ObjectState

CUBE = 1
MAX_OBJECT_SIZE_M = 50.0

_CLASS_COLORS = {"pedestrian": (1.0, 0.5, 0.0), "bicycle": (0.0, 1.0, 0.5), "truck": (0.6, 0.3, 1.0),
                 "bus": (0.6, 0.3, 1.0)}


def objects_from_markers(msg: Any, expected_frame: str | None = "map") -> tuple[ObjectsFrame, list[str]]:
    """Convert one perception MarkerArray into an ObjectsFrame plus warnings for skipped markers.

    The frame stamp is the newest marker header stamp (all markers of one message share it in practice).
    Raises AdapterError when the message holds no stamp at all (no ADD markers and no DELETEALL).
    """
    objects: list[ObjectState] = []
    warnings: list[str] = []
    stamps = []
    for marker in msg.markers:
        stamps.append(stamp_to_ns(marker.header.stamp))
        if marker.action != ADD:
            continue
        check_frame(marker.header, expected_frame, f"/perception/objects marker {marker.ns}/{marker.id}")
        obj, problem = _object_from_marker(marker)
        if problem:
            warnings.append(problem)
        else:
            objects.append(obj)
    if not stamps:
        raise AdapterError("/perception/objects: empty MarkerArray carries no stamp (send a DELETEALL marker)")
    return ObjectsFrame(stamp_ns=max(stamps), objects=objects), warnings


def _object_from_marker(marker: Any) -> tuple[ObjectState | None, str | None]:
    if marker.type != CUBE:
        return None, f"ignored object {marker.ns}/{marker.id}: type {marker.type} is not CUBE"
    p, s = marker.pose.position, marker.scale
    values = (p.x, p.y, s.x, s.y, s.z, marker.pose.orientation.z, marker.pose.orientation.w)
    if not all(math.isfinite(v) for v in values):
        return None, f"ignored object {marker.ns}/{marker.id}: non-finite pose or size"
    if not (0.0 < s.x <= MAX_OBJECT_SIZE_M and 0.0 < s.y <= MAX_OBJECT_SIZE_M):
        return None, f"ignored object {marker.ns}/{marker.id}: implausible size {s.x:.2f} x {s.y:.2f} m"
    speed = parse_key_values(marker.text).get("speed_mps")
    try:
        speed_mps = float(speed) if speed is not None else 0.0
    except ValueError:
        speed_mps = 0.0
    return ObjectState(
        track_id=int(marker.id), object_class=marker.ns or "unknown", x_m=float(p.x), y_m=float(p.y),
        yaw_rad=yaw_from_quaternion(marker.pose.orientation), length_m=float(s.x), width_m=float(s.y),
        height_m=float(s.z), speed_mps=speed_mps if math.isfinite(speed_mps) else 0.0), None


def objects_to_markers(frame: ObjectsFrame, factory: MessageFactory, frame_id: str = "map") -> Any:
    """Convert an ObjectsFrame into a MarkerArray: a DELETEALL first (clears vanished tracks), then CUBEs."""
    header = make_header(factory, frame.stamp_ns, frame_id)
    markers = [factory.new("visualization_msgs/msg/Marker", header=header, action=DELETEALL)]
    for obj in frame.objects:
        rgb = _CLASS_COLORS.get(obj.object_class, (0.2, 0.8, 1.0))
        markers.append(factory.new(
            "visualization_msgs/msg/Marker", header=header, ns=obj.object_class, id=int(obj.track_id),
            type=CUBE, action=ADD, pose=make_pose(factory, obj.x_m, obj.y_m, obj.yaw_rad, obj.height_m / 2.0),
            scale=factory.new("geometry_msgs/msg/Vector3", x=obj.length_m, y=obj.width_m, z=obj.height_m),
            color=color(factory, *rgb, 0.8), text=f"speed_mps={obj.speed_mps:.3f}"))
    return factory.new("visualization_msgs/msg/MarkerArray", markers=markers)
