"""vtt_ros: a ROS 2 planning stack implementing VTT, the value-based trajectory transformer."""

__version__ = "0.1.0"
