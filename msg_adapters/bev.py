"""``/planning/bev`` (sensor_msgs/Image) and ``/planning/bev_states`` (sensor_msgs/JointState).

The raster ``uint8 [C, H, W]`` is published as one Image with encoding ``8UC<C>`` (channels interleaved,
row 0 = farthest ahead, ``frame_id`` = ``base_link``). The dynamic states are published on
``/planning/bev_states`` as a JointState whose ``name`` lists :data:`vtt_ros.bev.STATE_NAMES` (the model's
dynamic-state features) then ``ego_x_m, ego_y_m, ego_yaw_rad`` (the ``map`` pose the raster was drawn at), and
whose ``position`` holds the values. Both messages carry the **identical header** (stamp = the odometry stamp the
raster was drawn at), so a consumer pairs them exactly by stamp.

Optionally the states also name the stamps of the inputs the raster was drawn from (:data:`INPUT_STAMP_NAMES`:
``perception_stamp_sec`` / ``_nanosec``, ``lights_stamp_sec`` / ``_nanosec``, seconds and nanoseconds apart so
that float64 holds them exactly); planner_node then checks the very perception frame the network saw.
"""

from __future__ import annotations

import re
from typing import Any

import cv2
import numpy as np

from msg_adapters.common import AdapterError, make_header, stamp_to_ns
from msg_adapters.factory import MessageFactory
from vtt_ros.bev.states import POSE_NAMES, STATE_NAMES, EgoPose
from vtt_ros.units import NS_PER_S

_ENCODING = re.compile(r"^8UC(\d+)$")
MAX_CHANNELS = 64
MAX_SIDE_PX = 4096


def bev_to_image(raster: np.ndarray, stamp_ns: int, factory: MessageFactory, frame_id: str = "base_link") -> Any:
    """``uint8 [C, H, W]`` -> sensor_msgs/Image ``8UC<C>``."""
    if raster.dtype != np.uint8 or raster.ndim != 3:
        raise AdapterError(f"BEV raster must be uint8 [C, H, W], got {raster.dtype} {raster.shape}")
    channels, height, width = raster.shape
    # cv2.merge interleaves [C, H, W] -> [H, W, C] about 2x faster than a numpy transpose copy
    interleaved = cv2.merge(list(raster)) if channels <= 512 else np.ascontiguousarray(raster.transpose(1, 2, 0))
    interleaved = interleaved.reshape(height, width, channels)
    return factory.new(
        "sensor_msgs/msg/Image", header=make_header(factory, stamp_ns, frame_id), height=height, width=width,
        encoding=f"8UC{channels}", is_bigendian=0, step=width * channels, data=interleaved.reshape(-1))


def rgb_to_image(rgb: np.ndarray, stamp_ns: int, factory: MessageFactory, frame_id: str = "base_link") -> Any:
    """``uint8 [H, W, 3]`` picture -> sensor_msgs/Image ``rgb8`` (what RViz and Foxglove display)."""
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise AdapterError(f"an rgb8 picture must be uint8 [H, W, 3], got {rgb.dtype} {rgb.shape}")
    height, width = rgb.shape[:2]
    return factory.new(
        "sensor_msgs/msg/Image", header=make_header(factory, stamp_ns, frame_id), height=height, width=width,
        encoding="rgb8", is_bigendian=0, step=width * 3, data=np.ascontiguousarray(rgb).reshape(-1))


def bev_from_image(msg: Any) -> tuple[int, np.ndarray]:
    """sensor_msgs/Image ``8UC<C>`` -> (stamp_ns, ``uint8 [C, H, W]``); AdapterError on any inconsistency."""
    match = _ENCODING.match(msg.encoding)
    if not match:
        raise AdapterError(f"/planning/bev: encoding '{msg.encoding}' is not 8UC<n>")
    channels, height, width = int(match.group(1)), int(msg.height), int(msg.width)
    if not (1 <= channels <= MAX_CHANNELS and 1 <= height <= MAX_SIDE_PX and 1 <= width <= MAX_SIDE_PX):
        raise AdapterError(f"/planning/bev: implausible shape {channels}x{height}x{width}")
    if int(msg.step) != width * channels:
        raise AdapterError(f"/planning/bev: step {msg.step} != width * channels = {width * channels}")
    data = np.frombuffer(memoryview(msg.data), dtype=np.uint8) if not isinstance(msg.data, np.ndarray) \
        else msg.data.astype(np.uint8, copy=False)
    if data.size != height * width * channels:
        raise AdapterError(f"/planning/bev: {data.size} bytes, expected {height * width * channels}")
    raster = data.reshape(height, width, channels).transpose(2, 0, 1)
    return stamp_to_ns(msg.header.stamp), np.ascontiguousarray(raster)


INPUT_STREAMS = ("perception", "lights")  # the stamped inputs a BEV frame is drawn from


def _stamp_names(stream: str) -> tuple[str, str]:
    """The two JointState names of a stream's stamp (seconds, nanoseconds)."""
    return f"{stream}_stamp_sec", f"{stream}_stamp_nanosec"


INPUT_STAMP_NAMES = tuple(name for stream in INPUT_STREAMS for name in _stamp_names(stream))


def states_to_msg(values: np.ndarray, pose: EgoPose, stamp_ns: int, factory: MessageFactory,
                  frame_id: str = "base_link", names: tuple[str, ...] = STATE_NAMES,
                  input_stamps_ns: dict[str, int] | None = None) -> Any:
    """State vector ``[len(names)]`` + the ego pose the raster was drawn at -> sensor_msgs/JointState.

    ``name`` = ``names`` (bev_node: all of STATE_NAMES) + POSE_NAMES; the pose lets a consumer place its outputs
    in ``map`` without a second, approximately synchronised odometry subscription. ``input_stamps_ns``: stream
    (one of INPUT_STREAMS) -> stamp of the frame of it drawn; a stream drawn from no frame is left out.
    """
    if values.shape != (len(names),):
        raise AdapterError(f"state vector must have shape ({len(names)},), got {values.shape}")
    stamps = input_stamps_ns or {}
    unknown = set(stamps) - set(INPUT_STREAMS)
    if unknown:
        raise AdapterError(f"input stamps of unknown streams {sorted(unknown)} (known: {list(INPUT_STREAMS)})")
    drawn = [stream for stream in INPUT_STREAMS if stream in stamps]
    extra_names = [name for stream in drawn for name in _stamp_names(stream)]
    extra_values = [v for stream in drawn for v in divmod(int(stamps[stream]), NS_PER_S)]
    position = np.concatenate([np.asarray(values, dtype=np.float64), [pose.x_m, pose.y_m, pose.yaw_rad],
                               np.asarray(extra_values, dtype=np.float64)])
    return factory.new("sensor_msgs/msg/JointState", header=make_header(factory, stamp_ns, frame_id),
                       name=[*names, *POSE_NAMES, *extra_names], position=position)


def input_stamps_from_msg(msg: Any) -> dict[str, int]:
    """The stamps of the inputs a BEV frame was drawn from (stream -> ns), from its /planning/bev_states; a
    stream the message does not name (drawn from no frame, or a bev_node that does not say) is absent."""
    received = list(msg.name)
    values = np.asarray(msg.position, dtype=np.float64)
    stamps = {}
    for stream in INPUT_STREAMS:
        sec_name, nanosec_name = _stamp_names(stream)
        if sec_name in received and nanosec_name in received and len(received) == len(values):
            sec, nanosec = values[received.index(sec_name)], values[received.index(nanosec_name)]
            if np.isfinite(sec) and np.isfinite(nanosec) and sec >= 0 and 0 <= nanosec < NS_PER_S:
                stamps[stream] = int(sec) * NS_PER_S + int(nanosec)
    return stamps


def states_from_msg(msg: Any, names: tuple[str, ...] = STATE_NAMES) -> tuple[int, np.ndarray, EgoPose]:
    """sensor_msgs/JointState -> (stamp_ns, float32 values of ``names`` in that order, ego pose in ``map``).

    Picked by name, so extra states are ignored; a missing one raises AdapterError naming it (e.g.
    ``speed_limit_mps`` from a bag recorded before bev_node published it).
    """
    received = list(msg.name)
    values = np.asarray(msg.position, dtype=np.float64)
    if len(received) != len(values):
        raise AdapterError(f"/planning/bev_states: {len(received)} names but {len(values)} values")
    missing = [n for n in (*names, *POSE_NAMES) if n not in received]
    if missing:
        raise AdapterError(f"/planning/bev_states: missing states {missing}")
    ordered = np.array([values[received.index(n)] for n in (*names, *POSE_NAMES)])
    if not np.all(np.isfinite(ordered)):
        raise AdapterError("/planning/bev_states: NaN or infinite state")
    pose = EgoPose(*(float(v) for v in ordered[len(names):]))
    return stamp_to_ns(msg.header.stamp), ordered[:len(names)].astype(np.float32), pose
