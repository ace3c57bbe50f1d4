# vtt-train --config params/train_speed_limits.yaml
# VTT at the 'default' size with the speed-limit inputs: the 'speed_limits' BEV channel (BEV preset 'fast_limits')
# and every dynamic state (speed_limit_mps included). bev_node and planner_node draw these inputs by default
# (params/bev.yaml): its checkpoint runs on their defaults.
model_preset: default
model_kind: vtt
model_overrides:
  state_names: [ego_speed_mps, ego_yaw_rate_radps, light_unknown, light_green, light_yellow, light_red,
                stop_line_distance_m, speed_limit_mps]
data:
  manifest: data/expert/manifest.json
  cache_dir: data/cache_fast_limits
  bev_preset: fast_limits
  augment_probability: 0.3
optim:
  batch_size: 16
  lr: 0.001
  weight_decay: 0.0001
  epochs: 6
  time_budget_s: 6000
  warmup_steps: 200
out_dir: out/train/vtt_speed_limits
seed: 0
num_threads: 2
log_every: 20
checkpoint_every: 500
