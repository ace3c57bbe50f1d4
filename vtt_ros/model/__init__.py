"""VTT planner model, baselines, losses and target builders (torch, ROS-free).

Typical use::

    cfg = ModelConfig.from_bev_config(bev_cfg, "default", kind="vtt")
    model = build_model(cfg)
    out = model(batch["bev"], batch["states"])          # PlannerOutput
    losses = compute_losses(out, batch, cfg)            # dict, losses["total"].backward()
"""

from vtt_ros.model.config import MODEL_KINDS, PRESETS, LossWeights, ModelConfig, preset
from vtt_ros.model.factory import build_model, count_parameters
from vtt_ros.model.grid import ACTION_OFFSETS, NUM_ACTIONS, STAY_ACTION, GridGeometry
from vtt_ros.model.losses import LOSS_NAMES, compute_losses
from vtt_ros.model.output import PlannerModel, PlannerOutput
from vtt_ros.model.targets import build_targets, expert_controls, footprint_targets, grid_path

__all__ = [
    "ACTION_OFFSETS", "LOSS_NAMES", "MODEL_KINDS", "NUM_ACTIONS", "PRESETS", "STAY_ACTION", "GridGeometry",
    "LossWeights", "ModelConfig", "PlannerModel", "PlannerOutput", "build_model", "build_targets",
    "compute_losses", "count_parameters", "expert_controls", "footprint_targets", "grid_path", "preset",
]
