"""Planner-side logic that is not the network: safety gate, safe stop, prediction, rule baselines (ROS-free)."""
