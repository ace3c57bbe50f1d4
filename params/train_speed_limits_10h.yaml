# vtt-train --config params/train_speed_limits_10h.yaml
# VTT at the 'default' (small, CPU) size with the speed-limit inputs (BEV preset 'fast_limits': the
# 'speed_limits' channel; every dynamic state, speed_limit_mps included) on the 10 h expert set (issue 14):
#   vtt-data generate --out data/expert10h --maps 75 --minutes 8 --seed 11 --workers 2
# bev_node and planner_node draw these inputs by default (params/bev.yaml): its checkpoint runs on their defaults.
model_preset: default
model_kind: vtt
model_overrides:
  state_names: [ego_speed_mps, ego_yaw_rate_radps, light_unknown, light_green, light_yellow, light_red,
                stop_line_distance_m, speed_limit_mps]
data:
  manifest: data/expert10h/manifest.json
  cache_dir: data/cache10h_fast_limits
  bev_preset: fast_limits
  augment_probability: 0.3
optim:
  batch_size: 16
  lr: 0.001
  weight_decay: 0.0001
  epochs: 3
  max_steps: 6500       # 1.8 epochs of the 10 h set (3605 steps each), 80 min here next to another run; the cosine schedule ends here
  time_budget_s: 7200   # a guard: stop (keeping the best checkpoint) after 2 h
  warmup_steps: 200
out_dir: out/train/vtt_limits10h
seed: 0
num_threads: 1
log_every: 20
checkpoint_every: 500
