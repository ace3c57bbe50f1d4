"""A model's inputs, picked by name from what the planner receives (ROS-free).

bev_node publishes every dynamic state (:data:`vtt_ros.bev.states.STATE_NAMES`) and the channels of its
:class:`~vtt_ros.bev.config.BevConfig`; a checkpoint names the states and channels it was trained on
(``ModelConfig.input_names``). The planner feeds the model exactly those, and refuses a checkpoint that needs an
input the node does not draw, with the reason.
"""

from __future__ import annotations

import numpy as np

from vtt_ros.bev.config import CHANNEL_OPTIONS, SPEED_LIMIT_CHANNEL, BevConfig
from vtt_ros.bev.states import LEGACY_STATE_NAMES, STATE_NAMES

_HINTS = {SPEED_LIMIT_CHANNEL: "set speed_limit_channel: true on bev_node and planner_node (their default; "
                               "--params-file params/bev_speed_limits.yaml after a file that turns it off)"}


def missing_channels(model_bev: BevConfig, node_bev: BevConfig) -> list[str]:
    """Channels the model reads that the node's BEV does not carry."""
    have = set(node_bev.channel_names)
    return [name for name in model_bev.channel_names if name not in have]


def check_model_inputs(model_bev: BevConfig, node_bev: BevConfig, what: str) -> None:
    """Raise ValueError (with what to set) when ``what`` reads a channel the node lacks, or reads the speed-limit
    channel on another scale than the node draws it."""
    missing = missing_channels(model_bev, node_bev)
    if missing:
        hints = "; ".join(_HINTS[m] for m in missing if m in _HINTS)
        raise ValueError(f"{what} needs BEV channel(s) {missing} that the node's BEV does not draw (it has "
                         f"{node_bev.channel_names})" + (f": {hints}" if hints else ""))
    if model_bev.speed_limit_channel and model_bev.speed_limit_max_mps != node_bev.speed_limit_max_mps:
        raise ValueError(f"{what} reads speed limits on the scale speed_limit_max_mps {model_bev.speed_limit_max_mps},"
                         f" the node draws {node_bev.speed_limit_max_mps}")


def geometry_fields(cfg: BevConfig) -> dict:
    """``cfg`` as a dict without the channel options (a model may read a subset of the node's channels)."""
    return {k: v for k, v in cfg.to_dict().items() if k not in CHANNEL_OPTIONS}


def channel_selection(model_bev: BevConfig, node_bev: BevConfig) -> list[int] | None:
    """Indices of the model's channels in the node's raster, or None when the layouts are the same."""
    if model_bev.channel_names == node_bev.channel_names:
        return None
    check_model_inputs(model_bev, node_bev, "the model")
    return [node_bev.channel_names.index(name) for name in model_bev.channel_names]


def received_state_names(model_state_names: tuple[str, ...] | list[str] | None) -> tuple[str, ...]:
    """The prefix of STATE_NAMES a planner needs from /planning/bev_states to feed ``model_state_names``
    (the legacy states at least: the safety gate and the hybrid planner read speed and yaw rate)."""
    if not model_state_names:
        return LEGACY_STATE_NAMES
    last = max(STATE_NAMES.index(name) for name in model_state_names)
    return STATE_NAMES[:max(last + 1, len(LEGACY_STATE_NAMES))]


def select_states(states: np.ndarray, model_state_names: tuple[str, ...]) -> np.ndarray:
    """The model's states from ``states`` ``[S]``: either exactly the model's (S = their count, taken as is) or a
    prefix of STATE_NAMES that holds them (bev_node's order). ValueError naming the missing state otherwise."""
    states = np.asarray(states)
    n = len(model_state_names)
    if states.shape == (n,):
        return states
    if states.ndim != 1 or states.shape[0] > len(STATE_NAMES):
        raise ValueError(f"states must be [S] with S = {n} (the model's) or <= {len(STATE_NAMES)} (STATE_NAMES "
                         f"order), got shape {tuple(states.shape)}")
    received = STATE_NAMES[:states.shape[0]]
    missing = [name for name in model_state_names if name not in received]
    if missing:
        raise ValueError(f"the model needs state(s) {missing} that the received states {list(received)} do not "
                         "carry")
    index = [received.index(name) for name in model_state_names]
    if index == list(range(n)):
        return states[:n]
    return states[index]
