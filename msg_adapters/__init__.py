"""The one place where ROS messages become core dataclasses and back.

Every ``*_from_*`` function reads fields by name, so it accepts rclpy messages and rosbags-deserialized
messages alike. Every ``*_to_*`` function takes a :class:`~msg_adapters.factory.MessageFactory` that decides
which flavour is built (:class:`RclpyFactory` for nodes, :class:`RosbagsFactory` for bag writing).
"""

from msg_adapters.bev import (
    bev_from_image,
    bev_to_image,
    input_stamps_from_msg,
    rgb_to_image,
    states_from_msg,
    states_to_msg,
)
from msg_adapters.candidates import candidates_from_markers, candidates_to_markers
from msg_adapters.clock import clock_from_msg, clock_to_msg
from msg_adapters.common import AdapterError, stamp_to_ns
from msg_adapters.factory import (
    MessageFactory,
    RclpyFactory,
    RosbagsFactory,
    deserialize_cdr,
    jazzy_typestore,
    rosbags_factory,
)
from msg_adapters.lights import lights_from_markers, lights_to_markers
from msg_adapters.map_markers import lane_map_from_markers, lane_map_to_markers
from msg_adapters.objects import objects_from_markers, objects_to_markers
from msg_adapters.occupancy import grid_to_occupancy, occupancy_to_array
from msg_adapters.odometry import ego_from_odometry, ego_to_odometry
from msg_adapters.route import route_from_path, route_to_path
from msg_adapters.trajectory import trajectory_from_path, trajectory_to_path

__all__ = [
    "AdapterError", "deserialize_cdr", "MessageFactory", "RclpyFactory", "RosbagsFactory", "jazzy_typestore",
    "rosbags_factory", "candidates_from_markers", "candidates_to_markers",
    "stamp_to_ns", "bev_from_image", "bev_to_image", "rgb_to_image", "states_from_msg", "states_to_msg",
    "input_stamps_from_msg",
    "clock_from_msg",
    "clock_to_msg", "lights_from_markers", "lights_to_markers", "lane_map_from_markers", "lane_map_to_markers",
    "objects_from_markers", "objects_to_markers", "ego_from_odometry", "ego_to_odometry", "route_from_path",
    "route_to_path", "trajectory_from_path", "trajectory_to_path", "grid_to_occupancy", "occupancy_to_array",
]
