"""Soft value iteration and SVF propagation vs a naive per-cell reference, and their properties."""

from __future__ import annotations

import math

import pytest
import torch

from vtt_ros.model.grid import ACTION_OFFSETS, STAY_ACTION
from vtt_ros.model.value_iteration import propagate_svf, soft_value_iteration, valid_moves

pytestmark = pytest.mark.usefixtures("single_torch_thread")


def naive_soft_vi(reward, goal, horizon, goal_miss_value):
    """Per-cell Python loops over nested lists: log-policies [K][H][W][9] (None = invalid move)."""
    h, w = len(reward), len(reward[0])
    value = [[goal_miss_value * (1.0 - goal[i][j]) for j in range(w)] for i in range(h)]
    policies = []
    for _ in range(horizon):
        new_value = [[0.0] * w for _ in range(h)]
        log_pi = [[[None] * 9 for _ in range(w)] for _ in range(h)]
        for i in range(h):
            for j in range(w):
                q = []
                for dr, dc in ACTION_OFFSETS:
                    i2, j2 = i + dr, j + dc
                    q.append(reward[i][j] + value[i2][j2] if 0 <= i2 < h and 0 <= j2 < w else None)
                m = max(v for v in q if v is not None)
                lse = m + math.log(sum(math.exp(v - m) for v in q if v is not None))
                new_value[i][j] = lse
                for a, v in enumerate(q):
                    log_pi[i][j][a] = None if v is None else v - lse
        value = new_value
        policies.append(log_pi)
    policies.reverse()
    return policies, value


def naive_svf(policies, start):
    h, w = len(policies[0]), len(policies[0][0])
    p = [[0.0] * w for _ in range(h)]
    p[start[0]][start[1]] = 1.0
    out = []
    for log_pi in policies:
        nxt = [[0.0] * w for _ in range(h)]
        for i in range(h):
            for j in range(w):
                for a, (dr, dc) in enumerate(ACTION_OFFSETS):
                    if log_pi[i][j][a] is not None:
                        nxt[i + dr][j + dc] += math.exp(log_pi[i][j][a]) * p[i][j]
        p = nxt
        out.append(p)
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_matches_naive_reference_on_5x5(seed):
    gen = torch.Generator().manual_seed(seed)
    h, w, k = 5, 5, 6
    reward = -torch.rand(2, h, w, generator=gen) * 3.0
    goal = torch.zeros(2, h, w)
    goal[0, 0, 4] = 1.0
    goal[1, 4, 0] = goal[1, 2, 2] = 1.0
    start = torch.tensor([[4, 1], [0, 3]])
    log_policy, value = soft_value_iteration(reward, goal, k, goal_miss_value=-8.0)
    svf = propagate_svf(log_policy, start)
    assert log_policy.shape == (2, k, 9, h, w) and svf.shape == (2, k, h, w) and value.shape == (2, h, w)
    for b in range(2):
        ref_pol, ref_value = naive_soft_vi(reward[b].tolist(), goal[b].tolist(), k, -8.0)
        ref_svf = naive_svf(ref_pol, start[b].tolist())
        assert torch.allclose(value[b], torch.tensor(ref_value), atol=1e-4)
        for step in range(k):
            for i in range(h):
                for j in range(w):
                    for a in range(9):
                        ref = ref_pol[step][i][j][a]
                        got = float(log_policy[b, step, a, i, j])
                        if ref is None:
                            assert math.exp(got) == 0.0
                        else:
                            assert got == pytest.approx(ref, abs=1e-4)
            assert torch.allclose(svf[b, step], torch.tensor(ref_svf[step]), atol=1e-5)


def test_policy_normalised_and_svf_sums_to_one_each_step():
    torch.manual_seed(0)
    reward = -torch.rand(3, 12, 9) * 5
    goal = (torch.rand(3, 12, 9) > 0.9).float()
    log_policy, _ = soft_value_iteration(reward, goal, 10)
    assert torch.allclose(log_policy.exp().sum(dim=2), torch.ones(3, 10, 12, 9), atol=1e-5)
    svf = propagate_svf(log_policy, torch.tensor([[11, 0], [5, 4], [0, 8]]))
    assert torch.allclose(svf.sum(dim=(-2, -1)), torch.ones(3, 10), atol=1e-5)
    assert (svf >= 0).all()


def test_off_map_moves_have_zero_probability_and_stay_is_always_possible():
    log_policy, _ = soft_value_iteration(torch.zeros(1, 4, 6), torch.zeros(1, 4, 6), 3)
    policy = log_policy.exp()
    valid = valid_moves(4, 6)
    assert (policy[:, :, ~valid] == 0).all()
    assert (policy[:, :, STAY_ACTION] > 0).all()
    assert torch.isfinite(log_policy).all()
    assert not valid[0, 0, 0] and not valid[8, 3, 5] and valid[STAY_ACTION].all()


def test_flat_reward_single_goal_moves_toward_goal():
    h, w, k = 15, 15, 16
    reward = torch.full((1, h, w), -0.1)
    goal = torch.zeros(1, h, w)
    goal[0, 1, 12] = 1.0
    log_policy, _ = soft_value_iteration(reward, goal, k)
    svf = propagate_svf(log_policy, torch.tensor([[13, 2]]))
    rows = torch.arange(h, dtype=torch.float32).view(h, 1)
    cols = torch.arange(w, dtype=torch.float32).view(1, w)
    dist = torch.maximum((rows - 1).abs(), (cols - 12).abs())  # Chebyshev distance = steps to the goal
    expected_dist = (svf[0] * dist).sum(dim=(-2, -1))
    assert (expected_dist[1:] <= expected_dist[:-1] + 1e-5).all()  # never moves away on average
    assert expected_dist[0] < 11.5  # first step already closer (start is 11 steps away)
    assert svf[0, -1, 1, 12] > 0.9  # after K >= 11 steps the mass sits on the goal


def test_gradients_flow_to_reward_and_are_finite():
    torch.manual_seed(0)
    reward = (-torch.rand(2, 8, 8)).requires_grad_()
    goal = torch.zeros(2, 8, 8)
    goal[:, 0, 4] = 1.0
    log_policy, _ = soft_value_iteration(reward, goal, 8)
    svf = propagate_svf(log_policy, torch.tensor([[7, 4], [7, 4]]))
    (svf[:, -1, 0, 0].sum() + log_policy[:, 0, 1, 7, 4].sum()).backward()
    assert reward.grad is not None and torch.isfinite(reward.grad).all()
    assert reward.grad.abs().sum() > 0


def test_raising_reward_of_a_cell_attracts_mass():
    reward = torch.full((1, 7, 7), -3.0)
    goal = torch.zeros(1, 7, 7)
    base = propagate_svf(soft_value_iteration(reward, goal, 4)[0], torch.tensor([[3, 3]]))
    reward[0, 1, 5] = -0.1
    boosted = propagate_svf(soft_value_iteration(reward, goal, 4)[0], torch.tensor([[3, 3]]))
    assert boosted[0, -1, 1, 5] > base[0, -1, 1, 5] * 1.5


def test_numerically_stable_in_fp32_with_large_rewards_and_bfloat16_input():
    reward = -torch.rand(1, 6, 6) * 1e4
    goal = torch.zeros(1, 6, 6)
    log_policy, value = soft_value_iteration(reward.bfloat16(), goal.bfloat16(), 12, goal_miss_value=-1e3)
    assert log_policy.dtype == torch.float32 and torch.isfinite(value).all()
    svf = propagate_svf(log_policy, torch.tensor([[5, 5]]))
    assert torch.isfinite(svf).all() and torch.allclose(svf.sum(dim=(-2, -1)), torch.ones(1, 12), atol=1e-5)


def test_temperature_sharpens_or_spreads_the_visitation():
    import torch

    from vtt_ros.model.value_iteration import propagate_svf, soft_value_iteration

    torch.manual_seed(0)
    reward = -torch.rand(1, 7, 7) - 0.1
    goal = torch.zeros(1, 7, 7)
    goal[0, 0, 6] = 1.0
    start = torch.tensor([[6, 0]])
    spread = []
    for tau in (0.3, 1.0, 3.0):
        log_policy, _ = soft_value_iteration(reward, goal, 10, -50.0, temperature=tau)
        svf = propagate_svf(log_policy, start)
        assert torch.allclose(svf.sum(dim=(2, 3)), torch.ones(1, 10), atol=1e-5)
        p = (svf[0].sum(dim=0) / 10).flatten().clamp(min=1e-12)
        spread.append(float(-(p * p.log()).sum()))  # entropy of the visitation over the horizon
    assert spread[0] < spread[1] < spread[2]
