"""Time constants shared by every module (ROS-free, imports nothing).

Stamps are int nanoseconds everywhere (ROS ``builtin_interfaces/Time``); ``NS_PER_S`` is an int so that
``seconds * NS_PER_S`` stays exact for integer seconds and ``stamp_ns / NS_PER_S`` is a float (true division).
"""

NS_PER_S = 1_000_000_000
NS_PER_MS = 1_000_000
