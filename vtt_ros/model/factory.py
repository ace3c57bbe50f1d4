"""``build_model``: the one place that maps ``ModelConfig.kind`` to a model class."""

from __future__ import annotations

from torch import nn

from vtt_ros.model.baselines import BcModel, P2tModel
from vtt_ros.model.config import MODEL_KINDS, ModelConfig
from vtt_ros.model.output import PlannerModel
from vtt_ros.model.vtt import VttModel

_CLASSES: dict[str, type[PlannerModel]] = {"vtt": VttModel, "vtn": VttModel, "p2t": P2tModel, "bc": BcModel}
assert set(_CLASSES) == set(MODEL_KINDS)


def build_model(cfg: ModelConfig) -> PlannerModel:
    """A freshly initialised model of ``cfg.kind`` ('vtt' | 'vtn' | 'p2t' | 'bc'); ValueError for anything else."""
    if cfg.kind not in _CLASSES:
        raise ValueError(f"unknown model kind '{cfg.kind}', choose one of {list(MODEL_KINDS)}")
    return _CLASSES[cfg.kind](cfg)


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
