"""Ego-centric BEV rasterization (ROS-free)."""

from vtt_ros.bev.config import BevConfig, preset
from vtt_ros.bev.inputs import BevInputs, InputLimits
from vtt_ros.bev.rasterizer import BevRasterizer, BevScene, PreparedMap
from vtt_ros.bev.states import STATE_NAMES, state_vector

__all__ = ["BevConfig", "preset", "BevInputs", "InputLimits", "BevRasterizer", "BevScene", "PreparedMap",
           "STATE_NAMES", "state_vector"]
