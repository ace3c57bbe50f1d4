"""Evaluation core (ROS-free): open-loop and closed-loop metrics, driving score."""
