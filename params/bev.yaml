# bev_node parameters (ROS 2 params file). Defaults = the paper's raster: 512 x 512 px at 0.2 m/px,
# ego rear axle at row 362 / col 256, heading up. For the fast 128 x 128 @ 0.8 m raster see bev_fast.yaml.
/**:
  ros__parameters:
    height_px: 512  # raster rows
    width_px: 512  # raster columns
    resolution_m: 0.2  # metres per pixel
    ego_row: 362  # row of the ego rear axle (heading up)
    ego_col: 256  # column of the ego rear axle
    history_s: 2.0  # obstacle history span, s
    history_step_s: 0.5  # one obstacle channel per this many s
    goal_block_px: 8  # goal-mask block size, px
    goal_dilate_blocks: 1  # goal region half size in blocks
    light_lookahead_m: 60.0  # stop lines beyond this do not count
    rate_hz: 10.0  # raster rate when trigger=timer
    trigger: "timer"  # 'timer': draw at rate_hz; 'odometry': draw for every new odometry message, once the perception and lights of the same stamp are in (or sync_timeout_s passed)
    sync_timeout_s: 0.2  # trigger=odometry: wall time to wait for same-stamp perception
    map_frame: "map"  # fixed frame of all inputs (REP 105)
    base_frame: "base_link"  # ego frame (rear axle)
    max_odometry_age_s: 0.5  # skip frames whose odometry is older than this
    max_objects_age_s: 1.0  # draw no obstacles when perception is older than this
    max_lights_age_s: 2.0  # treat lights as unknown when older than this
    vehicle:  # ego box relative to base_link (rear axle)
      length_m: 4.8  # ego length, m
      width_m: 1.9  # ego width, m
      rear_overhang_m: 1.0  # rear bumper behind rear axle, m
      wheelbase_m: 2.8  # wheelbase, m
