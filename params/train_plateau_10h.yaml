# vtt-train --config params/train_plateau_10h.yaml
# Continues the shipped checkpoint (params/train_slow_recovery_10h.yaml, its best.pt) on the same data until
# validation stops improving: validation every 500 steps, stop after 4 in a row that do not lower the best
# FDE@6s by 2 cm. The run first validates its starting weights, so it has to beat them; best.pt is the best seen.
# Why: the issue asks for the default trained "until validation stops improving"; the fine-tune's schedule
# ended while validation still improved (3.85 -> 3.68 m).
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
  lr: 0.00003           # a tenth of the fine-tune's peak (it ended at 1.5e-5): at 1e-4 the warm restart first
                        # raised validation FDE@6s to 3.77 m at step 500, which patience would read as a plateau
  weight_decay: 0.0001
  epochs: 3
  max_steps: 8400       # the cosine schedule's end (2 epochs of the augmented set) if patience never runs out
  time_budget_s: 3600   # a guard: keeps the whole default chain (base + fine-tune + this) near 2.5 h here
  warmup_steps: 100
  val_every: 500
  patience: 4           # 2000 steps (about 0.5 epochs) without a 2 cm gain: stop
  min_delta_m: 0.02
init_checkpoint: out/train/vtt_slow10h/best.pt
out_dir: out/train/vtt_plateau10h
seed: 0
num_threads: 1
log_every: 20
checkpoint_every: 500
