"""Fine-tune a checkpoint on an aggregated cache with the vtt-train machinery (Trainer: tqdm, TensorBoard,
checkpoints, resume), starting from the checkpoint's weights at a small learning rate."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from vtt_ros.train.checkpoint import read_checkpoint
from vtt_ros.train.config import DataConfig, OptimConfig, TrainConfig
from vtt_ros.train.loop import Trainer


@dataclasses.dataclass
class FinetuneSettings:
    """What changes from the checkpoint's own training config."""

    epochs: int = 1
    lr: float = 2e-4  # the shipped run's cosine schedule was at ~2.9e-4 when it stopped (epoch 4 of 6)
    warmup_steps: int = 50
    batch_size: int = 16
    max_steps: int | None = None
    time_budget_s: float | None = None
    train_limit: int | None = None
    val_limit: int | None = None
    val_batches: int | None = None
    num_threads: int = 1
    seed: int = 0
    checkpoint_every: int = 200


def finetune_config(checkpoint: Path, cache_dir: Path, out_dir: Path, settings: FinetuneSettings) -> TrainConfig:
    """The checkpoint's training config (same model and BEV) on ``cache_dir`` with the fine-tune settings."""
    saved = read_checkpoint(checkpoint).get("train_config")
    if saved is None:
        raise ValueError(f"{checkpoint} has no train_config: cannot fine-tune it with the same model config")
    cfg = TrainConfig.from_dict(saved)
    data = dataclasses.replace(cfg.data, cache_dir=str(cache_dir), train_limit=settings.train_limit,
                               val_limit=settings.val_limit)
    optim = dataclasses.replace(cfg.optim, epochs=settings.epochs, lr=settings.lr, warmup_steps=settings.warmup_steps,
                                batch_size=settings.batch_size, max_steps=settings.max_steps,
                                time_budget_s=settings.time_budget_s)
    return dataclasses.replace(cfg, data=DataConfig(**dataclasses.asdict(data)),
                               optim=OptimConfig(**dataclasses.asdict(optim)), out_dir=str(out_dir),
                               seed=settings.seed, num_threads=settings.num_threads, device="cpu",
                               val_batches=settings.val_batches, checkpoint_every=settings.checkpoint_every)


def finetune(checkpoint: Path, cfg: TrainConfig, data_hash: str) -> dict[str, Any]:
    """Train ``cfg`` starting from ``checkpoint``'s weights (or resume ``cfg.out_dir/last.pt``); the summary."""
    # a fresh run starts from the policy's weights, not from a random initialisation
    cfg = dataclasses.replace(cfg, init_checkpoint=str(checkpoint))
    return Trainer(cfg, data_hash, resume=True).train()
