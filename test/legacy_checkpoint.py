"""A tiny checkpoint in the format of the formerly shipped one (12 channels of BEV preset 'fast', the 7 legacy
states): written before inputs were named (no ``inputs``, no ``state_names``) and before ModelConfig held its
BevConfig (flat geometry fields, ``accel_max_mps2`` / ``curvature_max_1pm``). For the tests that old checkpoints
keep loading and planning now that the shipped one reads the speed limits."""

from __future__ import annotations

from pathlib import Path

import torch

from vtt_ros.bev import bev_preset
from vtt_ros.model.config import FLAT_CHANNELS, FLAT_GEOMETRY, FLAT_VEHICLE, ModelConfig
from vtt_ros.model.factory import build_model
from vtt_ros.train.checkpoint import FORMAT

LEGACY_BEV = bev_preset("fast")


def legacy_model_config_dict(cfg: ModelConfig) -> dict:
    """``cfg`` (on LEGACY_BEV) as the old flat dict: geometry, vehicle and channel indices as fields, no ``bev``,
    no ``state_names``, the old names of the kinematic bounds."""
    flat = {k: v for k, v in cfg.to_dict().items() if k not in ("bev", "state_names")}
    flat["accel_max_mps2"], flat["curvature_max_1pm"] = flat.pop("max_accel_mps2"), flat.pop("max_curvature_1pm")
    flat.update({old: getattr(cfg, old) for old in (*FLAT_GEOMETRY, *FLAT_VEHICLE, *FLAT_CHANNELS)})
    return flat


def save_legacy_checkpoint(path: Path, seed: int = 0) -> Path:
    """Write a tiny legacy VTT (weights from ``seed``) to ``path``; returns it."""
    cfg = ModelConfig.from_bev_config(LEGACY_BEV, "tiny")
    torch.manual_seed(seed)
    model = build_model(cfg)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"format": FORMAT, "model_config": legacy_model_config_dict(cfg), "bev_config": LEGACY_BEV.to_dict(),
                "state_dict": model.state_dict(), "data_hash": "legacy0000000000"}, path)
    return path
