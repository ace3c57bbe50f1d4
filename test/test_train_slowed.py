"""Speed perturbation (slowed copies): the ego slower than the expert, a target that speeds up again along the
expert's path, never ahead of the expert; built into the samples and the cache only when asked for."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from vtt_ros.bev import STATE_NAMES, bev_preset
from vtt_ros.logs.dataset import default_settings
from vtt_ros.logs.reader import read_log
from vtt_ros.scene import EgoState
from vtt_ros.train.augment import Augmentation, slow_sample, slowed_recovery
from vtt_ros.train.samples import SampleSpec, build_samples
from vtt_ros.traj.feasible import measure_motion

BAG = Path(__file__).resolve().parents[1] / "bags" / "signalised_left_turn"
DT_S = 0.5
T_S = DT_S * np.arange(1, 13)


def _arc(radius_m: float, speed_mps: float, times_s: np.ndarray) -> np.ndarray:
    """Positions on a left arc (a straight line for an infinite radius) from the origin, heading +x."""
    s = speed_mps * times_s
    if not np.isfinite(radius_m):
        return np.stack([s, 0 * s], 1)
    return np.stack([radius_m * np.sin(s / radius_m), radius_m * (1 - np.cos(s / radius_m))], 1)


@pytest.mark.parametrize("radius_m", [np.inf, 60.0, 30.0])
@pytest.mark.parametrize("slow_mps", [0.0, 2.0, 6.0])
def test_slowed_target_speeds_up_along_the_expert_path_and_stays_behind_it(radius_m, slow_mps):
    expert_mps = 10.0
    now = EgoState(0, 0.0, 0.0, 0.0, expert_mps)
    path = _arc(radius_m, expert_mps, np.arange(0, 61) * 0.1)  # the log's 10 Hz poses
    aug = Augmentation()
    target = slowed_recovery(now, path, np.full(12, expert_mps), slow_mps, DT_S, aug)
    assert target is not None
    speed = target[:, 3]
    # starts at the slowed speed, speeds up at about the recovery acceleration, ends near the expert's speed
    assert speed[0] == pytest.approx(slow_mps + aug.slow_recovery_accel_mps2 * DT_S, abs=0.3)
    assert np.all(np.diff(speed) > -0.2) and speed[-1] == pytest.approx(expert_mps, abs=0.5)
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(np.vstack([[0, 0], target[:, :2]]), axis=0).T))])
    assert np.all(travelled[1:] <= expert_mps * T_S + 0.3)  # never ahead of the expert on its path
    # on the path: each target point lies on the expert's arc
    dist = np.min(np.linalg.norm(target[:, None, :2] - _arc(radius_m, expert_mps, np.linspace(0, 6, 601))[None],
                                 axis=-1), axis=1)
    assert dist.max() < 0.2
    yaw = np.concatenate([[0.0], target[:, 2]])
    xy = np.vstack([[0.0, 0.0], target[:, :2]])
    peaks = measure_motion(xy[:, 0], xy[:, 1], yaw, DT_S, min_step_m=1.0).max_abs()
    assert peaks["accel_mps2"] <= 4.0 * 1.05 and peaks["curvature_1pm"] <= 0.2 * 1.05


def test_slowed_target_follows_the_expert_down_when_it_slows():
    """The expert brakes from 10 to 3 m/s: the target is never faster than the expert at the same time."""
    now = EgoState(0, 0.0, 0.0, 0.0, 10.0)
    expert_mps = np.interp(T_S, [0, 2, 4, 6], [10, 10, 3, 3])
    s = np.concatenate([[0.0], np.cumsum(np.interp(np.arange(1, 61) * 0.1, [0, 2, 4, 6], [10, 10, 3, 3]) * 0.1)])
    path = np.stack([s, 0 * s], 1)
    target = slowed_recovery(now, path, expert_mps, 4.0, DT_S, Augmentation())
    assert target is not None
    # the smoother rounds the braking off by a few tenths; the position never passes the expert's
    assert np.all(target[:, 3] <= expert_mps + 1.0)
    assert np.all(target[:, 0] <= np.interp(T_S, np.arange(0, 61) * 0.1, s) + 0.3)
    assert target[-1, 3] == pytest.approx(3.0, abs=0.6)


def _log_of(speeds_mps: np.ndarray) -> list[EgoState]:
    """A straight 10 Hz ego log with the given speeds."""
    x = np.concatenate([[0.0], np.cumsum(speeds_mps[:-1] * 0.1)])
    return [EgoState(int(k * 1e8), float(x[k]), 0.0, 0.0, float(v)) for k, v in enumerate(speeds_mps)]


def test_slow_sample_skips_an_expert_that_stops_or_stands():
    spec, aug = SampleSpec(), Augmentation(slow_probability=1.0)
    moving = _log_of(np.full(100, 8.0))
    got = slow_sample(moving[0], moving, spec, aug)
    assert got is not None
    slowed, target = got
    assert slowed.speed_mps < 0.7 * 8.0 + 1e-6 and (slowed.x_m, slowed.y_m) == (0.0, 0.0)
    stopping = _log_of(np.concatenate([np.full(30, 8.0), np.zeros(70)]))
    assert slow_sample(stopping[0], stopping, spec, aug) is None
    standing = _log_of(np.zeros(100))
    assert slow_sample(standing[0], standing, spec, aug) is None
    assert slow_sample(moving[50], moving, spec, aug) is None  # the log ends within the horizon


@pytest.fixture(scope="module")
def log():
    return read_log(BAG)


def _samples(log, aug: Augmentation | None) -> dict[str, np.ndarray]:
    return build_samples(log.lane_map, log.route, log.ego, log.objects, log.lights, bev_preset("fast_limits"),
                         SampleSpec(), aug, STATE_NAMES)


def test_slowed_copies_in_the_samples_share_the_pose_and_bev_of_their_frame(log):
    plain = _samples(log, None)
    mixed = _samples(log, Augmentation(probability=0.0, slow_probability=1.0))
    copies = np.flatnonzero(mixed["perturbed"])
    assert len(copies) > 0 and len(mixed["perturbed"]) == len(plain["perturbed"]) + len(copies)
    originals = copies - 1
    assert not mixed["perturbed"][originals].any()
    for i, j in zip(copies, originals, strict=True):
        assert np.array_equal(mixed["pose"][i], mixed["pose"][j]) and mixed["stamp_ns"][i] == mixed["stamp_ns"][j]
        assert np.array_equal(mixed["bev"][i], mixed["bev"][j])
        assert np.array_equal(mixed["future_occ"][i], mixed["future_occ"][j])
        speed = STATE_NAMES.index("ego_speed_mps")
        assert mixed["states"][i, speed] < mixed["states"][j, speed]
        # the other states (light, stop line, limit) are those of the same place
        others = [k for k, n in enumerate(STATE_NAMES) if n not in ("ego_speed_mps", "ego_yaw_rate_radps")]
        assert np.array_equal(mixed["states"][i, others], mixed["states"][j, others])
        # the target starts slower than the expert's own future
        assert mixed["future"][i, 0, 3] < mixed["future"][j, 0, 3]
    unperturbed = ~mixed["perturbed"]
    assert np.array_equal(mixed["future"][unperturbed], plain["future"])


def test_no_slowed_copies_leave_the_pose_perturbations_as_they_were(log):
    """slow_probability 0 draws nothing more from the random stream: caches built before it stay the same."""
    before = _samples(log, Augmentation(probability=0.5, rng=np.random.default_rng(3)))
    again = _samples(log, Augmentation(probability=0.5, slow_probability=0.0, rng=np.random.default_rng(3)))
    assert before["perturbed"].any()
    for key in ("future", "pose", "states"):
        assert np.array_equal(before[key], again[key])


def test_cache_settings_carry_the_slowed_copies():
    settings = default_settings("fast_limits", 0.3, STATE_NAMES, slow_probability=0.25)
    assert settings.slow_probability == 0.25
    assert dataclasses.asdict(default_settings("fast"))["slow_probability"] == 0.0
