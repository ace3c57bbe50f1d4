"""Expert log -> training samples, through exactly the preprocessing bev_node runs (ROS-free).

The log's messages are fed in stamp order into :class:`vtt_ros.bev.BevInputs` and drawn by
:class:`vtt_ros.bev.BevRasterizer`, as bev_node does with ``trigger: odometry`` on a bag replay; so a sample's
BEV equals the node's BEV for the same frame (tested). The expert's future is the ego odometry itself.

Arrays per sample (N samples per log):

=================  ======================  =============================================================
``bev``            uint8 [N, C, H, W]      the raster at the sample stamp
``states``         float32 [N, S]          dynamic states ``state_names`` (default LEGACY_STATE_NAMES)
``future``         float32 [N, T, 4]       expert (x m, y m, yaw rad, v m/s) in the ego frame at dt*(k+1)
``future_occ``     uint8 [N, T, H, W/8]    other objects' boxes at dt*(k+1), ego frame at the stamp, bit-packed
``stamp_ns``       int64 [N]
``pose``           float64 [N, 3]          ego (x, y, yaw) in map
``perturbed``      bool [N]                a perturbation-augmented copy (recovery trajectory as target): a
                                          moved pose or a slowed ego (vtt_ros.train.augment)
=================  ======================  =============================================================
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from vtt_ros.bev import BevConfig, BevInputLimits, BevInputs, BevRasterizer, BevScene, state_vector
from vtt_ros.bev.states import LEGACY_STATE_NAMES
from vtt_ros.geometry import world_to_ego, wrap_angle
from vtt_ros.scene import EgoState, LaneMap, ObjectsFrame, Route, TrafficLightsFrame
from vtt_ros.train.augment import Augmentation, perturb_sample, slow_sample
from vtt_ros.units import NS_PER_S


@dataclass
class SampleSpec:
    """Which frames become samples and how far the expert future reaches."""

    sample_every_s: float = 0.5
    horizon_steps: int = 12
    dt_s: float = 0.5
    warmup_s: float = 2.0  # skip the start until the obstacle history is full


def _events(lane_map: LaneMap, route: Route | None, ego: list[EgoState], objects: list[ObjectsFrame],
            lights: list[TrafficLightsFrame]) -> list[tuple[int, int, object]]:
    # (stamp, order, item): at equal stamps perception and lights arrive before the odometry that triggers a frame
    events = [(o.stamp_ns, 0, o) for o in objects] + [(f.stamp_ns, 1, f) for f in lights]
    events += [(e.stamp_ns, 2, e) for e in ego]
    events.sort(key=lambda ev: (ev[0], ev[1]))
    return events


def replay_rasters(lane_map: LaneMap, route: Route | None, ego: list[EgoState], objects: list[ObjectsFrame],
                   lights: list[TrafficLightsFrame], cfg: BevConfig,
                   want_stamps: set[int] | None = None, state_names: tuple[str, ...] = LEGACY_STATE_NAMES
                   ) -> Iterator[tuple[EgoState, np.ndarray, np.ndarray, BevScene]]:
    """Yield (ego, raster, states, scene) for each odometry message, as bev_node (trigger=odometry) draws them.

    ``want_stamps`` limits the (expensive) drawing to those odometry stamps; all messages are still fed in order.
    ``states``: the values of ``state_names`` (bev_node publishes all of STATE_NAMES).
    """
    inputs = BevInputs(cfg, BevInputLimits(max_odometry_age_s=1e9))
    rasterizer = BevRasterizer(cfg)
    inputs.update_map(lane_map)
    if route is not None:
        inputs.update_route(route)
    for stamp, kind, item in _events(lane_map, route, ego, objects, lights):
        if kind == 0:
            inputs.update_objects(item)
        elif kind == 1:
            inputs.update_lights(item)
        elif inputs.update_ego(item) is None and (want_stamps is None or stamp in want_stamps):
            scene, _reason = inputs.scene(stamp)
            if scene is None:
                continue
            inputs.mark_drawn(stamp)
            yield item, rasterizer.rasterize(scene), state_vector(item, scene.lane_map, scene.lights, cfg,
                                                                  state_names), scene


def expert_future(ego: list[EgoState], stamp_ns: int, spec: SampleSpec) -> np.ndarray | None:
    """Expert states ``[T, 4]`` in the ego frame at ``stamp + dt*(k+1)``, or None past the end of the log."""
    stamps = np.array([e.stamp_ns for e in ego], dtype=np.int64)
    targets = stamp_ns + (np.arange(1, spec.horizon_steps + 1) * spec.dt_s * NS_PER_S).astype(np.int64)
    if targets[-1] > stamps[-1]:
        return None
    t = (stamps - stamp_ns) / NS_PER_S
    tq = (targets - stamp_ns) / NS_PER_S
    x = np.interp(tq, t, [e.x_m for e in ego])
    y = np.interp(tq, t, [e.y_m for e in ego])
    yaw = np.interp(tq, t, np.unwrap([e.yaw_rad for e in ego]))
    v = np.interp(tq, t, [e.speed_mps for e in ego])
    now = ego[int(np.searchsorted(stamps, stamp_ns))]
    local = world_to_ego(np.stack([x, y], axis=1), now)
    rel_yaw = wrap_angle(yaw - now.yaw_rad)
    return np.column_stack([local, rel_yaw, v]).astype(np.float32)


def future_occupancy(objects: list[ObjectsFrame], now: EgoState, spec: SampleSpec,
                     rasterizer: BevRasterizer) -> np.ndarray:
    """Other objects at the future steps (nearest snapshot within dt/2), drawn in the current ego frame.

    Returns bit-packed uint8 ``[T, H, ceil(W / 8)]``.
    """
    cfg = rasterizer.cfg
    stamps = np.array([f.stamp_ns for f in objects], dtype=np.int64)
    occ = np.zeros((spec.horizon_steps, cfg.height_px, cfg.width_px), dtype=np.uint8)
    for k in range(spec.horizon_steps):
        target = now.stamp_ns + int(round((k + 1) * spec.dt_s * NS_PER_S))
        if len(stamps) == 0:
            break
        i = int(np.argmin(np.abs(stamps - target)))
        if abs(stamps[i] - target) <= spec.dt_s / 2 * NS_PER_S:
            rasterizer.draw_objects(occ[k], objects[i], now)
    return np.packbits(occ > 0, axis=-1)


SAMPLE_KEYS = ("bev", "states", "future", "future_occ", "stamp_ns", "pose", "perturbed")


def _append(rows: dict[str, list], raster: np.ndarray, states: np.ndarray, future: np.ndarray, occ: np.ndarray,
            ego: EgoState, perturbed: bool) -> None:
    for key, value in zip(SAMPLE_KEYS, (raster, states, future, occ, ego.stamp_ns, (ego.x_m, ego.y_m, ego.yaw_rad),
                                        perturbed), strict=True):
        rows[key].append(value)


def build_samples(lane_map: LaneMap, route: Route | None, ego: list[EgoState], objects: list[ObjectsFrame],
                  lights: list[TrafficLightsFrame], cfg: BevConfig, spec: SampleSpec,
                  augment: Augmentation | None = None,
                  state_names: tuple[str, ...] = LEGACY_STATE_NAMES) -> dict[str, np.ndarray]:
    """All samples of one log (see the module docstring); ``augment`` adds perturbed copies with recoveries;
    ``state_names``: the dynamic states stored (a model's ``state_names``)."""
    if len(ego) < 2:
        return _empty(cfg, spec, len(state_names))
    start = ego[0].stamp_ns + int(spec.warmup_s * NS_PER_S)
    step = int(spec.sample_every_s * NS_PER_S)
    wanted = {e.stamp_ns for e in ego if e.stamp_ns >= start and (e.stamp_ns - start) % step < NS_PER_S // 20}
    rasterizer = BevRasterizer(cfg)
    rows: dict[str, list] = {key: [] for key in SAMPLE_KEYS}
    for now, raster, states, scene in replay_rasters(lane_map, route, ego, objects, lights, cfg, wanted, state_names):
        future = expert_future(ego, now.stamp_ns, spec)
        if future is None:
            break
        occ = future_occupancy(objects, now, spec, rasterizer)
        _append(rows, raster, states, future, occ, now, False)
        if augment is not None and augment.rng.random() < augment.probability:
            perturbed = perturb_sample(scene, ego, spec, augment, rasterizer)
            if perturbed is not None:
                p_ego, p_raster, p_future = perturbed
                p_states = state_vector(p_ego, scene.lane_map, scene.lights, cfg, state_names)
                _append(rows, p_raster, p_states, p_future, future_occupancy(objects, p_ego, spec, rasterizer),
                        p_ego, True)
        # drawn only when asked for: the random stream (hence every cache built before) stays as it was
        if augment is not None and augment.slow_probability > 0 and augment.rng.random() < augment.slow_probability:
            slowed = slow_sample(now, ego, spec, augment)
            if slowed is not None:  # the same pose: the sample's own raster and occupancy
                s_ego, s_future = slowed
                s_states = state_vector(s_ego, scene.lane_map, scene.lights, cfg, state_names)
                _append(rows, raster, s_states, s_future, occ, s_ego, True)
    if not rows["bev"]:
        return _empty(cfg, spec, len(state_names))
    return {key: np.asarray(value) for key, value in rows.items()}


def _empty(cfg: BevConfig, spec: SampleSpec, num_states: int = len(LEGACY_STATE_NAMES)) -> dict[str, np.ndarray]:
    c, h, w, t = cfg.num_channels, cfg.height_px, cfg.width_px, spec.horizon_steps
    return {"bev": np.zeros((0, c, h, w), np.uint8), "states": np.zeros((0, num_states), np.float32),
            "future": np.zeros((0, t, 4), np.float32), "future_occ": np.zeros((0, t, h, (w + 7) // 8), np.uint8),
            "stamp_ns": np.zeros(0, np.int64), "pose": np.zeros((0, 3)), "perturbed": np.zeros(0, bool)}
