"""Checkpoints: model weights + the configs and data hash that made them (ROS-free).

Input set: ``inputs`` = ``{"states": [...], "channels": [...]}``, the names of the dynamic states and BEV channels
the model reads (``ModelConfig.input_names``; the same names are in its ``model_config``). A checkpoint without it
(written before inputs were named, e.g. the one shipped before the speed limits) reads the legacy inputs: the 7
states of ``LEGACY_STATE_NAMES`` and the channels of its BEV config.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import torch

from vtt_ros.bev import BevConfig
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.factory import build_model
from vtt_ros.model.output import PlannerModel

FORMAT = "vtt_ros.checkpoint/1"
DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "resources" / "vtt_default.pt"


class CheckpointError(ValueError):
    """A checkpoint file is missing, corrupt or of another format."""


def save_checkpoint(path: Path, model: torch.nn.Module, model_cfg: ModelConfig, bev_cfg: BevConfig,
                    extra: dict[str, Any]) -> None:
    """Atomically write a checkpoint (``extra``: train config, data hash, optimiser state, metrics ...)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {"format": FORMAT, "model_config": model_cfg.to_dict(), "bev_config": bev_cfg.to_dict(),
               "inputs": model_cfg.input_names, "state_dict": model.state_dict(), **extra}
    tmp = path.with_suffix(".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)


def read_checkpoint(path: Path | str) -> dict[str, Any]:
    """Load a checkpoint dict on the CPU; raises CheckpointError with the reason."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        # weights_only: tensors and plain containers only. A full unpickle would run whatever code a crafted
        # file names (planner_node loads the `checkpoint` parameter, which any participant on the domain may
        # set), and vtt_ros never writes anything else into a checkpoint.
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        if "global" not in str(err).lower():  # no foreign object named: a damaged file
            raise CheckpointError(f"cannot read checkpoint {path}: {err}") from err
        raise CheckpointError(f"refused to load {path}: it holds Python objects other than tensors and plain "
                              f"data, and unpickling those could execute code ({err})") from err
    except Exception as err:  # torch raises many types for a corrupt file
        raise CheckpointError(f"cannot read checkpoint {path}: {err}") from err
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a {FORMAT} checkpoint")
    return payload


def load_model(path: Path | str) -> tuple[PlannerModel, ModelConfig, BevConfig, dict[str, Any]]:
    """(model in eval mode, model config, the BEV config it was trained on (``model_cfg.bev``), the rest of the
    checkpoint). Checkpoints written before ModelConfig held its BevConfig (flat geometry fields, e.g. the one
    shipped before the speed limits) load too: their ``bev_config`` is the BEV the flat fields are folded into."""
    payload = read_checkpoint(path)
    model_cfg = ModelConfig.from_dict(payload["model_config"], BevConfig.from_dict(payload["bev_config"]))
    bev_cfg = model_cfg.bev
    recorded = payload.get("inputs")
    if recorded is not None and recorded != model_cfg.input_names:
        raise CheckpointError(f"{path}: its recorded inputs {recorded} do not match its model config's "
                              f"{model_cfg.input_names}")
    model = build_model(model_cfg)
    try:
        model.load_state_dict(payload["state_dict"])
    except RuntimeError as err:
        raise CheckpointError(f"{path}: weights do not fit the model config: {err}") from err
    model.eval()
    meta = {k: v for k, v in payload.items() if k not in ("state_dict", "optimizer", "scheduler")}
    return model, model_cfg, bev_cfg, meta


def export_checkpoint(src: Path, dst: Path) -> int:
    """Copy a training checkpoint without optimiser / scheduler state (what we ship); returns bytes written."""
    payload = read_checkpoint(src)
    for key in ("optimizer", "scheduler"):
        payload.pop(key, None)
    dst.parent.mkdir(parents=True, exist_ok=True)
    torch.save(payload, dst)
    return dst.stat().st_size
