"""Record :class:`vtt_ros.sim.episode.LogFrames` (core dataclasses) into a rosbag2 log with the project's topics.

Messages are built by the ``msg_adapters`` ``*_to_*`` functions with a rosbags factory (sharing default
sub-messages, :mod:`vtt_ros.logs.fast_factory`) and serialised with
the Jazzy type store, so a log holds exactly what the nodes consume:

=============================  ===============================  ======================================
topic                          type                             when
=============================  ===============================  ======================================
``/map/lanes``                 visualization_msgs/MarkerArray   once, first (transient local)
``/planning/route``            nav_msgs/Path                    once, at the first stamp (transient local)
``/clock``                     rosgraph_msgs/Clock              every step (10 Hz)
``/localization/odometry``     nav_msgs/Odometry                every step
``/perception/objects``        visualization_msgs/MarkerArray   every step
``/perception/traffic_lights`` visualization_msgs/MarkerArray   every step
=============================  ===============================  ======================================

Bag time stamps equal the message header stamps (simulated time).
"""

from __future__ import annotations

import json
from pathlib import Path

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer

from msg_adapters import (
    clock_to_msg,
    ego_to_odometry,
    jazzy_typestore,
    lane_map_to_markers,
    lights_to_markers,
    objects_to_markers,
    route_to_path,
)
from vtt_ros.logs.fast_factory import write_factory
from vtt_ros.sim.episode import LogFrames
from vtt_ros.topics import CLOCK, LATCHED_INPUT_NAMES, LIGHTS, LOG_INPUTS, MAP, OBJECTS, ODOMETRY, ROUTE

TOPIC_TYPES = {t.name: t.msg_type for t in LOG_INPUTS}  # topic -> ROS type, in connection order
WORLD_FILE = "world.json"


def offered_qos(latched: bool) -> Qos:
    """The QoS a bag records as offered: latched (transient-local, depth 1) or a reliable stream (depth 10)."""
    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, 1 if latched else 10, QosReliability.RELIABLE,
               QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE, zero, zero,
               QosLiveliness.AUTOMATIC, zero, False)


def write_log(path: Path, frames: LogFrames, custom_data: dict[str, str] | None = None,
              world_info: dict | None = None, storage: str = "mcap") -> Path:
    """Write ``frames`` as a rosbag2 directory at ``path`` (must not exist). Returns ``path``.

    ``custom_data`` goes into ``metadata.yaml`` (strings only); ``world_info`` (what re-creates the world:
    net, routes, seed, SUMO options, state file) is written as ``world.json`` inside the bag directory.
    """
    path = Path(path)
    if not frames.ego:
        raise ValueError("a log needs at least one ego state")
    ts, factory = jazzy_typestore(), write_factory()
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    writer = Writer(path, version=9, storage_plugin=plugin)
    for key, value in (custom_data or {}).items():
        writer.set_custom_data(key, str(value))
    with writer:
        conns = {topic: writer.add_connection(topic, msgtype, typestore=ts, serialization_format="cdr",
                                              offered_qos_profiles=[offered_qos(topic in LATCHED_INPUT_NAMES)])
                 for topic, msgtype in TOPIC_TYPES.items()}

        def put(topic: str, stamp_ns: int, msg: object) -> None:
            writer.write(conns[topic], int(stamp_ns), ts.serialize_cdr(msg, TOPIC_TYPES[topic]))

        first = frames.ego[0].stamp_ns
        put(MAP.name, first, lane_map_to_markers(frames.lane_map, first, factory))
        put(ROUTE.name, first, route_to_path(frames.route, factory))
        for ego, objects, lights in zip(frames.ego, frames.objects, frames.lights, strict=True):
            put(CLOCK.name, ego.stamp_ns, clock_to_msg(ego.stamp_ns, factory))
            put(ODOMETRY.name, ego.stamp_ns, ego_to_odometry(ego, factory))
            put(OBJECTS.name, objects.stamp_ns, objects_to_markers(objects, factory))
            put(LIGHTS.name, lights.stamp_ns, lights_to_markers(lights, factory))
    if world_info is not None:
        (path / WORLD_FILE).write_text(json.dumps(world_info, indent=2, sort_keys=True))
    return path
