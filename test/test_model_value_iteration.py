"""Soft value iteration and SVF propagation vs a naive per-cell reference, and their properties."""

from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F

from vtt_ros.model.grid import ACTION_OFFSETS, STAY_ACTION
from vtt_ros.model.value_iteration import (
    NEG_VALUE,
    SoftValueIteration,
    neighbour_values,
    propagate_svf,
    soft_value_iteration,
    soft_vi_svf_inference,
    valid_moves,
)

pytestmark = pytest.mark.usefixtures("single_torch_thread")


def naive_soft_vi(reward, goal, horizon, goal_miss_value, temperature=1.0):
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
                lse = m + temperature * math.log(sum(math.exp((v - m) / temperature) for v in q if v is not None))
                new_value[i][j] = lse
                for a, v in enumerate(q):
                    log_pi[i][j][a] = None if v is None else (v - lse) / temperature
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


def vi_and_svf(path, reward, goal, start, horizon, goal_miss_value, temperature):
    """(log_policy, svf, value) by the autograd functions or the buffered inference path."""
    if path == "inference":
        return soft_vi_svf_inference(reward, goal, start, horizon, goal_miss_value, temperature)
    log_policy, value = soft_value_iteration(reward, goal, horizon, goal_miss_value, temperature)
    return log_policy, propagate_svf(log_policy, start), value


@pytest.mark.parametrize("path", ["autograd", "inference"])
@pytest.mark.parametrize(("seed", "temperature"), [(0, 1.0), (1, 1.0), (2, 0.4), (3, 2.5)])
def test_matches_naive_reference_on_5x5(seed, temperature, path):
    gen = torch.Generator().manual_seed(seed)
    h, w, k = 5, 5, 6
    reward = -torch.rand(2, h, w, generator=gen) * 3.0
    goal = torch.zeros(2, h, w)
    goal[0, 0, 4] = 1.0
    goal[1, 4, 0] = goal[1, 2, 2] = 1.0
    start = torch.tensor([[4, 1], [0, 3]])
    log_policy, svf, value = vi_and_svf(path, reward, goal, start, k, -8.0, temperature)
    assert log_policy.shape == (2, k, 9, h, w) and svf.shape == (2, k, h, w) and value.shape == (2, h, w)
    for b in range(2):
        ref_pol, ref_value = naive_soft_vi(reward[b].tolist(), goal[b].tolist(), k, -8.0, temperature)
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


def unfold_reference(reward, goal, horizon, goal_miss_value, start):
    """The plain autograd formulation (masked ``unfold`` + ``log_softmax``, ``fold`` for the SVF) as a reference."""
    b, h, w = reward.shape
    valid = valid_moves(h, w)[None]
    value = goal_miss_value * (1.0 - goal)
    log_policies = []
    for _ in range(horizon):
        q = (reward[:, None] + F.unfold(value[:, None], 3, padding=1).view(b, 9, h, w)).masked_fill(~valid, NEG_VALUE)
        log_policy = torch.log_softmax(q, dim=1)
        value = q[:, STAY_ACTION] - log_policy[:, STAY_ACTION]
        log_policies.append(log_policy)
    log_policies.reverse()
    occupancy = torch.zeros(b, h * w).scatter_(1, (start[:, 0] * w + start[:, 1])[:, None], 1.0).view(b, h, w)
    svf = []
    for log_policy in log_policies:
        moved = (log_policy.exp() * occupancy[:, None]).view(b, 9, h * w)
        occupancy = F.fold(moved, output_size=(h + 2, w + 2), kernel_size=3)[:, 0, 1:-1, 1:-1]
        svf.append(occupancy)
    return torch.stack(log_policies, dim=1), torch.stack(svf, dim=1), value


def test_gradients_equal_the_plain_unfold_fold_formulation():
    torch.manual_seed(3)
    h, w, k = 9, 11, 10
    base = -torch.rand(2, h, w) * 2.0 - 8.0 * (torch.rand(2, h, w) > 0.8)  # obstacle-like penalties too
    goal = (torch.rand(2, h, w) > 0.9).float()
    start = torch.tensor([[8, 5], [0, 0]])
    weights = torch.rand(k, h, w)
    valid = valid_moves(h, w)
    grads, outputs = [], []
    for fn in ("fast", "reference"):
        reward = base.clone().requires_grad_()
        if fn == "fast":
            log_policy, value = soft_value_iteration(reward, goal, k, -50.0)
            svf = propagate_svf(log_policy, start)
        else:
            log_policy, svf, value = unfold_reference(reward, goal, k, -50.0, start)
        loss = (svf * weights).sum() + 1e-2 * (log_policy * valid).sum() + 1e-2 * value.sum()
        loss.backward()
        grads.append(reward.grad)
        outputs.append((log_policy.masked_fill(~valid, 0.0), svf, value))
    for fast, ref in zip(*outputs, strict=True):
        torch.testing.assert_close(fast, ref, atol=1e-4, rtol=1e-5)
    torch.testing.assert_close(grads[0], grads[1], atol=1e-4, rtol=1e-4)
    assert grads[0].abs().max() > 1e-2


@pytest.mark.parametrize("temperature", [1.0, 0.3, 4.0])
def test_inference_path_is_bit_identical_to_the_autograd_path(temperature):
    torch.manual_seed(4)
    reward = -torch.rand(3, 32, 32) * 3.0 - 10.0 * (torch.rand(3, 32, 32) > 0.8)
    goal = (torch.rand(3, 32, 32) > 0.95).float()
    start = torch.tensor([[22, 16], [0, 31], [31, 0]])
    vi = SoftValueIteration(24)
    with torch.inference_mode():
        fast = vi(reward, goal, start, temperature)
    log_policy, value = soft_value_iteration(reward, goal, 24, -50.0, temperature)
    for got, want in zip(fast, (log_policy, propagate_svf(log_policy, start), value), strict=True):
        assert torch.equal(got, want)
    needs_grad = reward.clone().requires_grad_()
    assert vi(needs_grad, goal, start)[1].requires_grad  # training takes the autograd path
    assert vi(reward, goal.clone().requires_grad_(), start)[1].requires_grad


def test_neighbour_values_zero_off_the_grid():
    values = torch.arange(12.0).view(1, 3, 4) + 1.0
    nb = neighbour_values(values)
    assert nb.shape == (1, 9, 3, 4)
    assert torch.equal(nb[0, STAY_ACTION], values[0])
    assert nb[0, 1, 1, 2] == values[0, 0, 2] and nb[0, 8, 1, 2] == values[0, 2, 3]
    assert nb[0, 0, 0, 0] == 0.0 and nb[0, 8, 2, 3] == 0.0
