"""Driving score of closed-loop episodes, CARLA-leaderboard style (ROS-free).

Per episode ``i``: ``DS_i = RC_i * prod_j penalty_j ** count_ij`` with RC in 0..1 (progress before the route ended;
off-road, a blocked ego and route deviation end it, see :mod:`vtt_ros.metrics.closed_loop`). The table reports
``DS = mean_i DS_i`` and ``RC = mean_i RC_i`` in percent, overall and per scenario type (an episode labelled with
several types counts in each).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from vtt_ros.metrics.closed_loop import (
    COLLISION_CLASSES,
    SCENARIO_TYPES,
    ClosedLoopConfig,
    ClosedLoopEpisode,
    EpisodeMetrics,
    evaluate_episode,
)


@dataclass
class ScoreConfig:
    """Infraction multipliers: each infraction multiplies the episode's score by its penalty (dimensionless, 0..1)."""

    pedestrian_penalty: float = 0.50  # per collision with a pedestrian
    vehicle_penalty: float = 0.60  # per collision with a vehicle (car, truck, bus, two-wheeler)
    static_penalty: float = 0.65  # per collision with anything else (static objects)
    red_light_penalty: float = 0.70  # per red light run


def score(episodes: Sequence[EpisodeMetrics], cfg: ScoreConfig | None = None) -> dict[str, Any]:
    """Driving score of one planner over its episodes: a plain dict for ``metrics.json``.

    Returns ``{"overall": {...}, "per_scenario": {type: {...}}, "episodes": [...], "config": {...}}`` where each
    summary holds the keys of :func:`summarize` and each episode its measures plus ``infraction_penalty`` and
    ``driving_score`` (0..1).
    """
    cfg = cfg or ScoreConfig()
    penalty = _calculate_collision_penalty(episodes, cfg) * _calculate_red_light_penalty(episodes, cfg)  # [E]
    completion = _calculate_route_completion(episodes)  # [E]
    driving = completion * penalty  # [E]
    per_scenario = {}
    for name in _scenario_names(episodes):
        member = np.array([name in e.scenario_types for e in episodes], dtype=bool)
        per_scenario[name] = summarize([e for e, m in zip(episodes, member, strict=True) if m],
                                       driving[member], penalty[member])
    rows = [{**e.to_dict(), "infraction_penalty": float(p), "driving_score": float(d)}
            for e, p, d in zip(episodes, penalty, driving, strict=True)]
    return {"overall": summarize(list(episodes), driving, penalty), "per_scenario": per_scenario,
            "episodes": rows, "config": asdict(cfg)}


def score_episodes(episodes: Sequence[ClosedLoopEpisode], closed_loop_cfg: ClosedLoopConfig | None = None,
                   cfg: ScoreConfig | None = None) -> dict[str, Any]:
    """:func:`evaluate_episode` on each recorded episode, then :func:`score`."""
    return score([evaluate_episode(e, closed_loop_cfg) for e in episodes], cfg)


def _calculate_collision_penalty(episodes: Sequence[EpisodeMetrics], cfg: ScoreConfig) -> np.ndarray:
    """``[E]`` product of the collision multipliers."""
    counts = np.array([[e.collisions.get(name, 0) for name in COLLISION_CLASSES] for e in episodes]).reshape(-1, 3)
    factors = np.array([cfg.pedestrian_penalty, cfg.vehicle_penalty, cfg.static_penalty])
    return np.prod(factors[None] ** counts, axis=1)


def _calculate_red_light_penalty(episodes: Sequence[EpisodeMetrics], cfg: ScoreConfig) -> np.ndarray:
    """``[E]`` red-light multiplier."""
    return cfg.red_light_penalty ** np.array([e.red_light_violations for e in episodes], dtype=float)


def _calculate_route_completion(episodes: Sequence[EpisodeMetrics]) -> np.ndarray:
    """``[E]`` route completion 0..1."""
    return np.array([e.route_completion for e in episodes], dtype=float)


def _scenario_names(episodes: Sequence[EpisodeMetrics]) -> list[str]:
    """Scenario types present, the paper's order first, then any others alphabetically."""
    present = {name for e in episodes for name in e.scenario_types}
    return [n for n in SCENARIO_TYPES if n in present] + sorted(present - set(SCENARIO_TYPES))


def summarize(episodes: Sequence[EpisodeMetrics], driving: np.ndarray, penalty: np.ndarray) -> dict[str, Any]:
    """Aggregate of a group of episodes; rates per km are over the distance driven (None when nothing was driven)."""
    n = len(episodes)
    if n == 0:
        return {"episodes": 0}
    km = sum(e.distance_m for e in episodes) / 1000.0
    hours = sum(e.end_time_s for e in episodes) / 3600.0
    collisions = {name: sum(e.collisions.get(name, 0) for e in episodes) for name in COLLISION_CLASSES}
    red = sum(e.red_light_violations for e in episodes)
    out: dict[str, Any] = {
        "episodes": n,
        "driving_score_pct": 100.0 * float(np.mean(driving)),
        "route_completion_pct": 100.0 * float(np.mean([e.route_completion for e in episodes])),
        "progress_pct": _mean_pct([e.progress_at_expert_time for e in episodes]),
        "infraction_penalty": float(np.mean(penalty)),
        "completed_pct": _pct(e.status == "completed" for e in episodes),
        "distance_km": km,
        "driving_time_h": hours,
    }
    for name, count in collisions.items():
        out[f"collisions_{name}"] = count
        out[f"collisions_{name}_per_km"] = _per(count, km)
    out["collisions_per_km"] = _per(sum(collisions.values()), km)
    out["collisions_per_route"] = sum(collisions.values()) / n
    out["red_lights"] = red
    out["red_lights_per_km"] = _per(red, km)
    out["red_lights_per_route"] = red / n
    for status in ("off_road", "blocked", "route_deviation"):
        out[f"{status}_end_pct"] = _pct(e.status == status for e in episodes)
    out["offroad_time_pct"] = 100.0 * sum(e.offroad_time_s for e in episodes) / max(3600.0 * hours, 1e-9)
    out["speeding_time_pct"] = 100.0 * sum(e.speeding_time_s for e in episodes) / max(3600.0 * hours, 1e-9)
    out["speed_excess_mean_mps"] = float(np.mean([e.speed_excess_mean_mps for e in episodes]))
    out["speed_excess_max_mps"] = float(max(e.speed_excess_max_mps for e in episodes))
    for key in ("max_abs_lon_accel_mps2", "max_abs_lon_jerk_mps3", "max_abs_lat_accel_mps2"):
        out[f"mean_{key}"] = float(np.mean([getattr(e, key) for e in episodes]))
    out["comfortable_pct"] = _pct(e.comfortable for e in episodes)
    out["free_road_speed_pct"] = _mean_pct([e.free_road_speed_ratio for e in episodes])
    out["free_road_episodes"] = sum(e.free_road_speed_ratio is not None for e in episodes)
    return out


def _mean_pct(values: Sequence[float | None]) -> float | None:
    """Mean of the known values in percent (None when none is known)."""
    known = [v for v in values if v is not None]
    return 100.0 * float(np.mean(known)) if known else None


def _pct(flags: Iterable[bool]) -> float:
    values = list(flags)
    return 100.0 * sum(bool(v) for v in values) / max(len(values), 1)


def _per(count: float, km: float) -> float | None:
    return float(count / km) if km > 0 else None


def safe_stop_totals(reasons: Mapping[str, int], reported_frames: int) -> dict[str, Any]:
    """The safe-stop part of an ``overall`` summary: ``safe_stop_frames_pct`` (frames where a stop replaced the
    plan, None without reported frames), ``safe_stop_frames``, ``reported_frames`` and ``safe_stop_reasons``
    (reason -> frames, most frequent first)."""
    counts = Counter(reasons)
    stopped = sum(counts.values())
    return {"safe_stop_frames_pct": 100.0 * stopped / reported_frames if reported_frames else None,
            "safe_stop_frames": stopped, "reported_frames": reported_frames,
            "safe_stop_reasons": dict(counts.most_common())}
