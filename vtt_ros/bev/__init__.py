"""Ego-centric BEV rasterization (ROS-free)."""

from vtt_ros.bev.config import BevConfig, bev_preset
from vtt_ros.bev.inputs import BevInputLimits, BevInputs
from vtt_ros.bev.rasterizer import BevRasterizer, BevScene, PreparedMap
from vtt_ros.bev.states import LEGACY_STATE_NAMES, STATE_NAMES, state_vector

__all__ = ["BevConfig", "bev_preset", "BevInputs", "BevInputLimits", "BevRasterizer", "BevScene", "PreparedMap",
           "LEGACY_STATE_NAMES", "STATE_NAMES", "state_vector"]
