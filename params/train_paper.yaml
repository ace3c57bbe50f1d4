# vtt-train --config params/train_paper.yaml  (paper-size VTT on the 512 x 512 @ 0.2 m BEV: for GPUs / torchrun)
# torchrun --nproc-per-node 2 -m vtt_ros.train_cli --config params/train_paper.yaml
model_preset: paper
model_kind: vtt
data:
  manifest: data/expert/manifest.json
  cache_dir: data/cache_paper
  bev_preset: paper
  augment_probability: 0.3
optim:
  batch_size: 8
  lr: 0.0003
  epochs: 20
  warmup_steps: 1000
out_dir: out/train/vtt_paper
seed: 0
num_threads: 2
