"""``/perception/traffic_lights`` (MarkerArray) <-> :class:`vtt_ros.scene.TrafficLightsFrame`.

One SPHERE per controlled stop line: ``id`` = stop line id (as in ``/map/lanes`` ns ``stop_lines``),
``pose`` = stop line centre, ``text`` = ``red`` | ``yellow`` | ``green`` | ``unknown``.
"""

from __future__ import annotations

from typing import Any

from msg_adapters.common import AdapterError, check_frame, color, make_header, make_pose, stamp_to_ns
from msg_adapters.factory import MessageFactory
from msg_adapters.map_markers import ADD, DELETEALL
from vtt_ros.scene import LightState, TrafficLight, TrafficLightsFrame

SPHERE = 2
_STATE_COLORS = {LightState.RED: (1.0, 0.0, 0.0), LightState.YELLOW: (1.0, 0.8, 0.0),
                 LightState.GREEN: (0.0, 1.0, 0.0), LightState.UNKNOWN: (0.5, 0.5, 0.5)}


def lights_from_markers(msg: Any, expected_frame: str | None = "map") -> TrafficLightsFrame:
    """Convert a traffic-light MarkerArray; unparseable states become UNKNOWN."""
    lights = []
    stamps = []
    for marker in msg.markers:
        stamps.append(stamp_to_ns(marker.header.stamp))
        if marker.action != ADD:
            continue
        check_frame(marker.header, expected_frame, f"/perception/traffic_lights marker {marker.id}")
        p = marker.pose.position
        lights.append(TrafficLight(int(marker.id), LightState.parse(marker.text), float(p.x), float(p.y)))
    if not stamps:
        raise AdapterError("/perception/traffic_lights: empty MarkerArray carries no stamp")
    return TrafficLightsFrame(stamp_ns=max(stamps), lights=lights)


def lights_to_markers(frame: TrafficLightsFrame, factory: MessageFactory, frame_id: str = "map") -> Any:
    """Convert a TrafficLightsFrame into a MarkerArray (DELETEALL first)."""
    header = make_header(factory, frame.stamp_ns, frame_id)
    markers = [factory.new("visualization_msgs/msg/Marker", header=header, action=DELETEALL)]
    for light in frame.lights:
        markers.append(factory.new(
            "visualization_msgs/msg/Marker", header=header, ns="traffic_lights", id=int(light.stop_line_id),
            type=SPHERE, action=ADD, pose=make_pose(factory, light.x_m, light.y_m, 0.0, 3.0),
            scale=factory.new("geometry_msgs/msg/Vector3", x=1.0, y=1.0, z=1.0),
            color=color(factory, *_STATE_COLORS[light.state]), text=light.state.name.lower()))
    return factory.new("visualization_msgs/msg/MarkerArray", markers=markers)
