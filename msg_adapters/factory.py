"""Build messages of either flavour (rclpy classes or rosbags dataclasses) from the same code.

Reading needs no factory: both flavours expose the same field names, so the ``*_from_*`` adapters just read
attributes. Writing does: rclpy classes have keyword defaults and want ``array.array`` for numeric sequences,
rosbags dataclasses want every field and numpy arrays. A factory hides that difference behind ``new()``.
"""

from __future__ import annotations

import array
import importlib
from functools import cache, lru_cache
from typing import Any, Protocol

import numpy as np

# ROS primitive name -> (numpy dtype, array.array typecode)
_PRIMITIVES: dict[str, tuple[str, str]] = {
    "bool": ("bool", "B"), "boolean": ("bool", "B"),
    "byte": ("uint8", "B"), "octet": ("uint8", "B"), "char": ("uint8", "B"),
    "int8": ("int8", "b"), "uint8": ("uint8", "B"),
    "int16": ("int16", "h"), "uint16": ("uint16", "H"),
    "int32": ("int32", "i"), "uint32": ("uint32", "I"),
    "int64": ("int64", "q"), "uint64": ("uint64", "Q"),
    "float32": ("float32", "f"), "float": ("float32", "f"),
    "float64": ("float64", "d"), "double": ("float64", "d"),
}


# Default values declared in .msg files (rclpy honours them, rosbags' type store does not carry them).
_MSG_DEFAULTS: dict[tuple[str, str], Any] = {("geometry_msgs/msg/Quaternion", "w"): 1.0}


class MessageFactory(Protocol):
    """Creates messages by ROS type name, e.g. ``new('std_msgs/msg/Header', frame_id='map')``."""

    def new(self, msgtype: str, **fields: Any) -> Any:
        """Return a message of ``msgtype``; missing fields get their ROS defaults."""
        ...


class RclpyFactory:
    """Factory for rclpy (rosidl_generator_py) message classes."""

    def new(self, msgtype: str, **fields: Any) -> Any:
        cls = rclpy_class(msgtype)
        if not any(isinstance(value, np.ndarray) for value in fields.values()) and \
                not _rclpy_octet_fields(msgtype).intersection(fields):
            return cls(**fields)  # the common case (poses, headers): a message is built per field per pose
        field_types = _rclpy_field_types(msgtype)
        arrays = {name: _to_rclpy_sequence(value, field_types.get(name, ""))
                  for name, value in fields.items() if isinstance(value, np.ndarray)}
        plain = {name: _to_rclpy_scalar(value, field_types.get(name, ""))
                 for name, value in fields.items() if name not in arrays}
        msg = cls(**plain)
        for name, value in arrays.items():
            # the setter takes an array.array as is; the constructor would copy it element by element (~10 ms
            # for a 3 MB image)
            setattr(msg, name, value)
        return msg


@cache
def rclpy_class(msgtype: str) -> type:
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


@cache
def _rclpy_field_types(msgtype: str) -> dict[str, str]:
    return dict(rclpy_class(msgtype).get_fields_and_field_types())


@cache
def _rclpy_octet_fields(msgtype: str) -> frozenset[str]:
    return frozenset(name for name, kind in _rclpy_field_types(msgtype).items() if kind == "octet")


def _to_rclpy_scalar(value: Any, field_type: str) -> Any:
    # rclpy maps the .msg type `byte` (idl octet) to a 1-byte `bytes`; rosbags and our adapters use an int
    if field_type == "octet" and isinstance(value, int):
        return bytes([value])
    return value


def _to_rclpy_sequence(value: np.ndarray, field_type: str) -> Any:
    # 'sequence<uint8>' or 'sequence<int8, 100>' -> array.array (fast path; assigning a numpy array to an
    # rclpy sequence field iterates it element by element, ~20 ms for 512x512).
    if field_type.startswith("sequence<"):
        elem = field_type[len("sequence<"):].split(",")[0].rstrip(">").strip()
        if elem in _PRIMITIVES:
            dtype, code = _PRIMITIVES[elem]
            out = array.array(code)
            out.frombytes(memoryview(np.ascontiguousarray(value, dtype=dtype).reshape(-1)).cast("B"))
            return out
    return value


class RosbagsFactory:
    """Factory for rosbags typestore dataclasses (every field required, numeric sequences as numpy)."""

    def __init__(self, typestore: Any) -> None:
        self.typestore = typestore

    def new(self, msgtype: str, **fields: Any) -> Any:
        _consts, fielddefs = self.typestore.fielddefs[msgtype]
        values = {}
        for name, desc in fielddefs:
            if name in fields:
                values[name] = self._convert(fields.pop(name), desc)
            elif (msgtype, name) in _MSG_DEFAULTS:
                values[name] = _MSG_DEFAULTS[(msgtype, name)]
            else:
                values[name] = self._default(desc)
        if fields:
            raise TypeError(f"{msgtype} has no field(s) {sorted(fields)}")
        return self.typestore.types[msgtype](**values)

    def _convert(self, value: Any, desc: tuple) -> Any:
        nodetype, detail = desc
        if int(nodetype) in (3, 4):  # ARRAY, SEQUENCE
            (elem_nodetype, elem_detail), _length = detail
            if int(elem_nodetype) == 1 and elem_detail[0] != "string":
                return np.asarray(value, dtype=_PRIMITIVES[elem_detail[0]][0])
            return list(value)
        return value

    def _default(self, desc: tuple) -> Any:
        nodetype, detail = desc
        kind = int(nodetype)
        if kind == 1:  # BASE
            return _base_default(detail[0])
        if kind == 2:  # NAME
            return self.new(detail)
        (elem_nodetype, elem_detail), length = detail
        if kind == 3:  # fixed ARRAY
            if int(elem_nodetype) == 1 and elem_detail[0] != "string":
                return np.zeros(length, dtype=_PRIMITIVES[elem_detail[0]][0])
            return [self._default((elem_nodetype, elem_detail)) for _ in range(length)]
        if int(elem_nodetype) == 1 and elem_detail[0] != "string":
            return np.zeros(0, dtype=_PRIMITIVES[elem_detail[0]][0])
        return []


def _base_default(typename: str) -> Any:
    if typename == "string":
        return ""
    if typename in ("bool", "boolean"):
        return False
    if typename.startswith("float") or typename == "double":
        return 0.0
    return 0


@lru_cache(maxsize=1)
def jazzy_typestore() -> Any:
    """The rosbags type store for ROS 2 Jazzy (lazy import: rosbags is only needed for bags)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def rosbags_factory() -> RosbagsFactory:
    """A factory for the Jazzy rosbags type store."""
    return RosbagsFactory(jazzy_typestore())


# Fast-CDR (rclpy) sizes a buffer as if every empty float64 sequence were 8-byte aligned and leaves the unused
# tail in the message (seen with sensor_msgs/JointState: 8 trailing bytes); rosbags' strict size check rejects it.
MAX_FASTCDR_TAIL_BYTES = 8


def deserialize_cdr(raw: bytes | memoryview, msgtype: str, typestore: Any | None = None) -> Any:
    """Deserialize CDR with rosbags, tolerating Fast-CDR's few trailing alignment bytes (see above)."""
    from rosbags.serde import SerdeError

    store = typestore or jazzy_typestore()
    try:
        return store.deserialize_cdr(raw, msgtype)
    except SerdeError as err:
        if "size mismatch" not in str(err):
            raise
        msgdef = store.get_msgdef(msgtype)
        func = msgdef.deserialize_cdr_le if bool(raw[1]) else msgdef.deserialize_cdr_be
        message, pos = func(raw[4:], 0, msgdef.cls, store)
        if len(raw) - (pos + 4) > MAX_FASTCDR_TAIL_BYTES + 3:
            raise
        return message
