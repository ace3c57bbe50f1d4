"""Training configuration: one YAML file (``params/train_*.yaml``) -> typed dataclasses (ROS-free)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml


@dataclass
class DataConfig:
    manifest: str = "data/expert/manifest.json"  # written by `vtt-data generate`
    cache_dir: str = "data/cache_fast"  # built by `vtt-dataset build` (or by vtt-train when missing)
    bev_preset: str = "fast"
    augment_probability: float = 0.3
    slow_probability: float = 0.0  # slowed copies (speed perturbation, vtt_ros.train.augment) per training sample
    train_limit: int | None = None  # cap the number of samples (tests, smoke runs)
    val_limit: int | None = None


@dataclass
class OptimConfig:
    batch_size: int = 16
    lr: float = 1e-3
    weight_decay: float = 1e-4
    epochs: int = 6
    max_steps: int | None = None  # stop after this many optimiser steps (tests)
    time_budget_s: float | None = None  # stop (with a checkpoint) when the wall time is spent
    grad_clip: float = 5.0
    warmup_steps: int = 200
    # Validation every this many steps (besides at each epoch's end and at the stop); None: at epoch ends only.
    val_every: int | None = None
    # Stop when this many validations in a row have not lowered the best FDE@6s by min_delta_m (None: never):
    # "trained until validation stops improving", with best.pt kept from the best validation.
    patience: int | None = None
    min_delta_m: float = 0.0


@dataclass
class TrainConfig:
    """Everything one training run needs; saved into every checkpoint."""

    model_preset: str = "default"
    model_kind: str = "vtt"
    model_overrides: dict[str, Any] = field(default_factory=dict)
    data: DataConfig = field(default_factory=DataConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    out_dir: str = "out/train/vtt_default"
    seed: int = 0
    num_threads: int = 2
    device: str = "auto"  # "auto" (cuda when available), "cpu", "cuda", "cuda:1", ...
    log_every: int = 20
    checkpoint_every: int = 500  # steps; a checkpoint is also written after every epoch
    val_batches: int | None = None  # cap validation batches (tests)
    init_checkpoint: str | None = None  # a fresh run starts from these weights (same model config): fine-tuning

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> TrainConfig:
        _reject_unknown(cls, values, "train config")
        values = dict(values)
        if "data" in values:
            _reject_unknown(DataConfig, values["data"], "data")
            values["data"] = DataConfig(**values["data"])
        if "optim" in values:
            _reject_unknown(OptimConfig, values["optim"], "optim")
            values["optim"] = OptimConfig(**values["optim"])
        return cls(**values)

    @classmethod
    def from_yaml(cls, path: Path | str) -> TrainConfig:
        text = Path(path).read_text()
        values = yaml.safe_load(text) or {}
        if not isinstance(values, dict):
            raise ValueError(f"{path}: expected a mapping at the top level")
        return cls.from_dict(values)


def _reject_unknown(cls: type, values: dict[str, Any], what: str) -> None:
    known = {f.name for f in fields(cls)}
    unknown = set(values) - known
    if unknown:
        raise ValueError(f"unknown {what} keys: {sorted(unknown)} (known: {sorted(known)})")
