# vtt-train --config params/train_default.yaml
# The shipped checkpoint: VTT at the 'default' (small, CPU) size on the fast 128 x 128 @ 0.8 m BEV.
# Data: `vtt-data generate --out data/expert --maps 20 --minutes 8 --seed 7 --workers 2` (about 4 min here).
model_preset: default
model_kind: vtt
data:
  manifest: data/expert/manifest.json
  cache_dir: data/cache_fast
  bev_preset: fast
  augment_probability: 0.3
optim:
  batch_size: 16
  lr: 0.001
  weight_decay: 0.0001
  epochs: 6
  time_budget_s: 6000  # stop (and keep the best checkpoint) after 100 min on 2 cores
  warmup_steps: 200
out_dir: out/train/vtt_default
seed: 0
num_threads: 2
log_every: 20
checkpoint_every: 500
