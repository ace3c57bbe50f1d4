"""Evaluation core (ROS-free): open-loop and closed-loop metrics, driving score, reports and figures.

The vtt-replay harness that produces the episodes is :mod:`vtt_ros.harness`."""
