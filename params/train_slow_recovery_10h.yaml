# vtt-train --config params/train_slow_recovery_10h.yaml
# Fine-tunes the speed-limit VTT (params/train_speed_limits_10h.yaml, its best.pt) on the same 10 h expert set
# with slowed copies added (data.slow_probability: per training sample, a copy with the ego slower than the expert
# and a target that speeds up again along the expert's path; vtt_ros.train.augment). Why: in closed loop the
# network's plans kept the ego creeping where the expert would drive on (issue 14). Its own cache, built first.
model_preset: default
model_kind: vtt
model_overrides:
  state_names: [ego_speed_mps, ego_yaw_rate_radps, light_unknown, light_green, light_yellow, light_red,
                stop_line_distance_m, speed_limit_mps]
data:
  manifest: data/expert10h/manifest.json
  cache_dir: data/cache10h_fast_limits_slow
  bev_preset: fast_limits
  augment_probability: 0.3
  slow_probability: 0.3
optim:
  batch_size: 16
  lr: 0.0003            # where the first run's cosine schedule was a third of the way in; it decays to 0 here
  weight_decay: 0.0001
  epochs: 1
  max_steps: 3000       # 0.7 epochs of the augmented set, about 30 min here
  time_budget_s: 3600
  warmup_steps: 100
init_checkpoint: out/train/vtt_limits10h/best.pt
out_dir: out/train/vtt_slow10h
seed: 0
num_threads: 1
log_every: 20
checkpoint_every: 500
