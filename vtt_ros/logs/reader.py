"""Read an expert log (rosbag2, mcap or sqlite3) back into the core dataclasses the nodes see.

Public API (reused by training, replay and the demo)::

    log = read_log("bags/left_turn")
    log.lane_map            # LaneMap from /map/lanes (the first message)
    log.route               # Route from /planning/route (None if absent)
    log.ego                 # list[EgoState], one per /localization/odometry message, time order
    log.objects             # list[ObjectsFrame] from /perception/objects
    log.lights              # list[TrafficLightsFrame] from /perception/traffic_lights
    log.clock_ns            # list[int] from /clock
    log.metadata            # custom_data of metadata.yaml (map id, scenario types, seed, ...)
    log.world               # world.json (how to re-create the SUMO world) or {}

Conversion goes through ``msg_adapters`` ``*_from_*`` functions, exactly as the nodes convert live messages.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.highlevel import AnyReader

from msg_adapters import (
    clock_from_msg,
    ego_from_odometry,
    jazzy_typestore,
    lane_map_from_markers,
    lights_from_markers,
    objects_from_markers,
    route_from_path,
)
from vtt_ros.logs.writer import WORLD_FILE
from vtt_ros.scene import EgoState, LaneMap, ObjectsFrame, Route, TrafficLightsFrame
from vtt_ros.topics import CLOCK, LIGHTS, MAP, OBJECTS, ODOMETRY, ROUTE


class LogError(ValueError):
    """A log cannot be read (missing path, not a rosbag2 directory, no map or odometry)."""


@dataclass
class LogData:
    """One log as core dataclasses; every list is in bag time order, stamps are integer nanoseconds."""

    path: Path
    lane_map: LaneMap
    route: Route | None = None
    ego: list[EgoState] = field(default_factory=list)
    objects: list[ObjectsFrame] = field(default_factory=list)
    lights: list[TrafficLightsFrame] = field(default_factory=list)
    clock_ns: list[int] = field(default_factory=list)
    metadata: dict[str, str] = field(default_factory=dict)
    world: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last ego state, seconds."""
        return (self.ego[-1].stamp_ns - self.ego[0].stamp_ns) / 1e9 if len(self.ego) > 1 else 0.0

    @property
    def scenario_types(self) -> list[str]:
        """Scenario labels stored in the log's metadata (empty if none)."""
        text = self.metadata.get("scenario_types", "")
        return [t for t in text.split(",") if t]


def read_log(path: Path | str) -> LogData:
    """Read a rosbag2 log directory into :class:`LogData`; raises :class:`LogError` with a clear message."""
    path = Path(path)
    if not (path / "metadata.yaml").is_file():
        raise LogError(f"not a rosbag2 log (no metadata.yaml): {path}")
    try:
        with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
            log = LogData(path=path, lane_map=LaneMap(), metadata=_custom_data(reader))
            have_map = False
            for connection, _stamp, raw in reader.messages():
                msg = reader.deserialize(raw, connection.msgtype)
                have_map = _add_message(log, connection.topic, msg, have_map)
    except LogError:
        raise
    except Exception as err:  # rosbags raises several reader error types
        raise LogError(f"cannot read log {path}: {err}") from err
    if not have_map:
        raise LogError(f"log {path} has no {MAP.name} message")
    world_file = path / WORLD_FILE
    log.world = json.loads(world_file.read_text()) if world_file.is_file() else {}
    return log


def _custom_data(reader: AnyReader) -> dict[str, str]:
    custom = {}
    for sub in reader.readers:
        metadata = getattr(getattr(sub, "storage", None), "metadata", None)
        custom.update(getattr(metadata, "custom", None) or {})
    return custom


def _add_message(log: LogData, topic: str, msg: object, have_map: bool) -> bool:
    if topic == MAP.name and not have_map:
        log.lane_map, warnings = lane_map_from_markers(msg)
        log.warnings += warnings
        return True
    if topic == ROUTE.name:
        log.route = route_from_path(msg)
    elif topic == ODOMETRY.name:
        log.ego.append(ego_from_odometry(msg))
    elif topic == OBJECTS.name:
        frame, warnings = objects_from_markers(msg)
        log.objects.append(frame)
        log.warnings += warnings
    elif topic == LIGHTS.name:
        log.lights.append(lights_from_markers(msg))
    elif topic == CLOCK.name:
        log.clock_ns.append(clock_from_msg(msg))
    return have_map
