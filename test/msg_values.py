"""Compare ROS messages by value across flavours (rclpy classes vs rosbags dataclasses)."""

from __future__ import annotations

import array
from typing import Any

import numpy as np

from msg_adapters import jazzy_typestore

_FLOAT32 = {"float", "float32"}


def to_plain(msg: Any, float32: bool = False) -> Any:
    """Recursively turn a message of either flavour into dicts / lists / Python scalars.

    float32 fields are rounded to float32 (rclpy keeps the Python float in memory and rounds only on the wire).
    """
    if hasattr(msg, "get_fields_and_field_types"):  # rclpy (a scalar `byte` field is a 1-byte bytes there)
        return {name: getattr(msg, name)[0] if kind == "octet" else to_plain(getattr(msg, name), kind in _FLOAT32)
                for name, kind in msg.get_fields_and_field_types().items()}
    if hasattr(msg, "__msgtype__"):  # rosbags: the type store lists the fields (constants are attributes too)
        _consts, fielddefs = jazzy_typestore().fielddefs[msg.__msgtype__]
        return {name: to_plain(getattr(msg, name), desc[0] == 1 and desc[1][0] in _FLOAT32)
                for name, desc in fielddefs}
    if isinstance(msg, (np.ndarray, array.array, bytes, bytearray, list, tuple)):
        return [to_plain(v) for v in (msg.tolist() if isinstance(msg, np.ndarray) else msg)]
    if isinstance(msg, np.generic):
        msg = msg.item()
    if float32 and isinstance(msg, float):
        return float(np.float32(msg))
    return msg
