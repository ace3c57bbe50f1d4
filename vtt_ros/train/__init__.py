"""Training: log -> samples (the bev_node preprocessing), datasets, the training loop (ROS-free)."""
