"""The ROS side of replay: publish bag messages to the running stack and record its outputs (rclpy + rosbags)."""
