# bev_node, fast raster: the paper's 102.4 m field of view at 0.8 m/px (128 x 128 px).
# Use with: bev_node --ros-args --params-file params/bev.yaml --params-file params/bev_fast.yaml
/**:
  ros__parameters:
    height_px: 128
    width_px: 128
    resolution_m: 0.8
    ego_row: 90
    ego_col: 64
    goal_block_px: 2
