"""Every ROS topic of the stack, named once: name, message type and QoS role (ROS-free, imports nothing).

QoS roles (the profiles are in ``vtt_ros.nodes.common.QOS_BY_ROLE``, which needs rclpy):

- ``latched``: one message kept for late joiners (reliable, transient-local, depth 1; like nav2's map);
- ``stream``: reliable, volatile, depth 10 (a slow consumer sees the newest data rather than a backlog);
- ``diagnostics``: reliable, volatile, depth 10 (``/diagnostics``, as every ROS node publishes it).

Nodes, harness, log writer/reader, benchmarks and tests refer to these constants, never to a name literal.
"""

from __future__ import annotations

from dataclasses import dataclass

LATCHED, STREAM, DIAGNOSTICS = "latched", "stream", "diagnostics"

MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
NAV_PATH = "nav_msgs/msg/Path"
OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
JOINT_STATE = "sensor_msgs/msg/JointState"


@dataclass(frozen=True)
class Topic:
    """One topic: ``name`` (absolute), ``msg_type`` (``pkg/msg/Type``), ``qos`` (a role above)."""

    name: str
    msg_type: str
    qos: str


# -- inputs of the stack (what a log / bag replay publishes) ---------------------------------------------
MAP = Topic("/map/lanes", MARKER_ARRAY, LATCHED)
ROUTE = Topic("/planning/route", NAV_PATH, LATCHED)
CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", STREAM)
OBJECTS = Topic("/perception/objects", MARKER_ARRAY, STREAM)
LIGHTS = Topic("/perception/traffic_lights", MARKER_ARRAY, STREAM)
ODOMETRY = Topic("/localization/odometry", "nav_msgs/msg/Odometry", STREAM)
# -- bev_node -> planner_node ---------------------------------------------------------------------------
BEV = Topic("/planning/bev", "sensor_msgs/msg/Image", STREAM)
BEV_STATES = Topic("/planning/bev_states", JOINT_STATE, STREAM)
# the BEV drawn as an rgb8 picture for RViz / Foxglove (published only while someone subscribes)
BEV_RGB = Topic("/planning/bev_rgb", "sensor_msgs/msg/Image", STREAM)
# -- planner_node -------------------------------------------------------------------------------------
TRAJECTORY = Topic("/planning/trajectory", NAV_PATH, LATCHED)
NUM_COST_MAPS = 12  # one grid per 0.5 s plan step, t = 0.5 .. 6.0 s
COST_MAPS = tuple(Topic(f"/planning/cost_map_{k:02d}", OCCUPANCY_GRID, LATCHED) for k in range(NUM_COST_MAPS))
COST_MAP_AGGREGATED = Topic("/planning/cost_map_aggregated", OCCUPANCY_GRID, LATCHED)
ROUTE_SVF = Topic("/planning/route_svf", OCCUPANCY_GRID, LATCHED)
CANDIDATES = Topic("/planning/candidates", MARKER_ARRAY, STREAM)  # hybrid / rules: every proposal and its scores
DIAGNOSTICS_TOPIC = Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", DIAGNOSTICS)
# -- controller_node ----------------------------------------------------------------------------------
CMD_TWIST = Topic("/control/cmd_twist", "geometry_msgs/msg/TwistStamped", STREAM)
ACTUATION = Topic("/control/actuation", JOINT_STATE, STREAM)
PREDICTED_PATH = Topic("/control/predicted_path", NAV_PATH, STREAM)

# The recorded inputs of a log, in the order a log lists them.
LOG_INPUTS = (MAP, ROUTE, CLOCK, ODOMETRY, OBJECTS, LIGHTS)
# Names of the log inputs written and replayed latched (map and route: sent once, before the first frame).
LATCHED_INPUT_NAMES = frozenset(t.name for t in LOG_INPUTS if t.qos == LATCHED)
# Every grid the planner publishes (cost maps first, in time order).
GRIDS = (*COST_MAPS, COST_MAP_AGGREGATED, ROUTE_SVF)
