"""The shipped default checkpoint: small, reads the speed limits (BEV preset 'fast_limits', every state), loads as
planner_node's default, plans sensibly on a known scene."""

from __future__ import annotations

import numpy as np

from vtt_ros import examples
from vtt_ros.bev import STATE_NAMES, BevInputs, BevRasterizer, bev_preset, state_vector
from vtt_ros.planning.vtt_backend import TorchBackend
from vtt_ros.train.checkpoint import DEFAULT_CHECKPOINT, read_checkpoint

S = 1_000_000_000


def test_shipped_checkpoint_is_small_and_complete():
    assert DEFAULT_CHECKPOINT.stat().st_size < 20 * 1024 * 1024
    payload = read_checkpoint(DEFAULT_CHECKPOINT)
    assert "optimizer" not in payload and payload["model_config"]["kind"] == "vtt"
    assert payload["bev_config"] == bev_preset("fast_limits").to_dict() and len(payload["data_hash"]) == 16
    assert payload["inputs"] == {"states": list(STATE_NAMES), "channels": bev_preset("fast_limits").channel_names}


def test_default_backend_drives_forward_on_an_open_road():
    backend = TorchBackend(num_threads=1)  # no path: the shipped default
    cfg = bev_preset("fast_limits")  # the nodes' default raster
    backend.check_bev(cfg)
    inputs = BevInputs(cfg)
    inputs.update_map(examples.intersection_map())
    route = examples.left_turn_route()
    inputs.update_route(route)
    ego = examples.ego_approaching(10 * S, distance_m=60.0, speed_mps=8.0)
    inputs.update_objects(examples.traffic(10 * S, -20.0))  # nobody near the ego yet
    inputs.update_ego(ego)
    scene, _ = inputs.scene(10 * S)
    raster = BevRasterizer(cfg).rasterize(scene)
    out = backend.infer(raster, state_vector(ego, scene.lane_map.lane_map, None, cfg))
    plan = out.trajectory_ego
    assert plan.shape == (12, 4) and np.all(np.isfinite(plan))
    assert plan[-1, 0] > 10.0 and abs(plan[5, 1]) < 3.0  # goes ahead, stays near its lane for 3 s
    assert out.cost_maps.shape[0] == 12 and 0.0 <= out.cost_maps.min() and out.cost_maps.max() <= 1.0
