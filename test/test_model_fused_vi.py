"""The compiled exponential-space soft VI + SVF kernel (vtt_ros.model.fused_vi) against the log-space code."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_model_value_iteration import naive_soft_vi, naive_svf

from vtt_ros.bev import STATE_NAMES
from vtt_ros.model import fused_vi
from vtt_ros.model.value_iteration import SoftValueIteration, soft_vi_svf_inference
from vtt_ros.planning.vtt_backend import TorchBackend

pytestmark = pytest.mark.usefixtures("single_torch_thread")


def test_kernel_is_built_by_the_install():
    # setup.py builds it (optional only for machines without a compiler); this machine has one
    assert fused_vi.available()


@pytest.mark.parametrize(("seed", "temperature"), [(0, 1.0), (2, 0.4), (3, 2.5)])
def test_matches_naive_reference_on_5x5(seed, temperature):
    gen = torch.Generator().manual_seed(seed)
    reward = -torch.rand(2, 5, 5, generator=gen) * 3.0
    goal = torch.zeros(2, 5, 5)
    goal[0, 0, 4] = 1.0
    goal[1, 4, 0] = 0.6  # fractional goal values take the kernel's general exp path
    goal[1, 2, 2] = 1.0
    start = torch.tensor([[4, 1], [0, 3]])
    svf, value = fused_vi.soft_vi_svf(reward, goal, start, 6, -8.0, temperature)
    for b in range(2):
        ref_pol, ref_value = naive_soft_vi(reward[b].tolist(), goal[b].tolist(), 6, -8.0, temperature)
        ref_svf = naive_svf(ref_pol, start[b].tolist())
        assert torch.allclose(value[b], torch.tensor(ref_value), atol=1e-4)
        for step in range(6):
            assert torch.allclose(svf[b, step], torch.tensor(ref_svf[step]), atol=1e-5)


@pytest.mark.parametrize("temperature", [0.3, 1.0, 5.0])
@pytest.mark.parametrize("goal_fraction", [0.05, 0.0])
def test_equals_the_torch_inference_path_on_the_planner_grid(temperature, goal_fraction):
    gen = torch.Generator().manual_seed(7)
    reward = -torch.rand(2, 32, 32, generator=gen) * 3.0
    goal = (torch.rand(2, 32, 32, generator=gen) < goal_fraction).float()
    start = torch.tensor([[31, 16], [20, 5]])
    _, svf_ref, value_ref = soft_vi_svf_inference(reward, goal, start, 24, -50.0, temperature)
    svf, value = fused_vi.soft_vi_svf(reward, goal, start, 24, -50.0, temperature)
    assert svf.dtype == torch.float32 and svf.shape == svf_ref.shape and value.shape == value_ref.shape
    assert torch.allclose(svf, svf_ref, atol=1e-4)
    assert torch.allclose(value, value_ref, rtol=1e-5, atol=1e-3)
    assert torch.allclose(svf.sum(dim=(2, 3)), torch.ones(2, 24), atol=1e-5)


def goal_behind_case() -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The planner frame that once fooled the kernel (made synthetic): the goal 9 cells behind the ego through
    expensive cells, cheap cells ahead. At a low temperature the off-goal terminal value (-50 / tau) underflows,
    and treating it as -inf sends the mass to the goal although staying ahead is cheaper."""
    reward = torch.full((1, 32, 32), -13.0)
    reward[0, 8:14, 12:20] = -0.2  # a cheap stretch ahead of the ego
    goal = torch.zeros(1, 32, 32)
    goal[0, 31, 14:16] = 1.0
    return reward, goal, torch.tensor([[22, 16]])


def test_an_underflow_that_would_change_the_answer_is_reported():
    reward, goal, start = goal_behind_case()
    _, svf_ref, _ = soft_vi_svf_inference(reward, goal, start, 24, -50.0, 0.05)
    assert svf_ref[0, -1, :22].sum() > 0.99  # the exact answer ends ahead of the ego (row 22), not at the goal
    assert fused_vi.soft_vi_svf(reward, goal, start, 24, -50.0, 0.05) is None
    svf, _ = fused_vi.soft_vi_svf(reward, goal, start, 24, -50.0, 1.0)  # no underflow at tau = 1: same answer
    _, svf_ref, _ = soft_vi_svf_inference(reward, goal, start, 24, -50.0, 1.0)
    assert torch.allclose(svf, svf_ref, atol=1e-4)


@pytest.mark.parametrize("seed", range(6))
def test_low_temperatures_are_exact_or_refused(seed):
    gen = torch.Generator().manual_seed(seed)
    reward = -torch.rand(1, 32, 32, generator=gen) * float(torch.randint(1, 15, (1,), generator=gen))
    goal = (torch.rand(1, 32, 32, generator=gen) < 0.02).float()
    start = torch.randint(0, 32, (1, 2), generator=gen)
    for temperature in (0.05, 0.1, 0.2):
        out = fused_vi.soft_vi_svf(reward, goal, start, 24, -50.0, temperature)
        if out is not None:
            _, svf_ref, value_ref = soft_vi_svf_inference(reward, goal, start, 24, -50.0, temperature)
            assert torch.allclose(out[0], svf_ref, atol=1e-4)
            assert torch.allclose(out[1], value_ref, rtol=1e-5, atol=1e-3)


def test_scratch_is_reused_across_shapes_and_calls():
    gen = torch.Generator().manual_seed(1)
    for h, w, k in [(32, 32, 24), (7, 11, 3), (32, 32, 24), (7, 11, 3)]:
        reward = -torch.rand(1, h, w, generator=gen) * 2.0
        goal = torch.zeros(1, h, w)
        goal[0, 0, w - 1] = 1.0
        start = torch.tensor([[h - 1, 0]])
        svf, value = fused_vi.soft_vi_svf(reward, goal, start, k)
        _, svf_ref, value_ref = soft_vi_svf_inference(reward, goal, start, k)
        assert torch.allclose(svf, svf_ref, atol=1e-5) and torch.allclose(value, value_ref, atol=1e-3)


def test_underflow_is_reported_not_returned():
    # the ego sits in a pocket > 700 tau below the best cell: every move out of it underflows in double
    reward = torch.zeros(1, 8, 8)
    reward[0, 5:, :] = -400.0
    goal = torch.zeros(1, 8, 8)
    goal[0, 0, 0] = 1.0
    assert fused_vi.soft_vi_svf(reward, goal, torch.tensor([[7, 7]]), 8, -50.0, 0.05) is None


def test_module_falls_back_to_torch_on_underflow_and_counts_it():
    vi = SoftValueIteration(8, -50.0)
    vi.need_log_policy = False
    reward = torch.zeros(1, 8, 8)
    reward[0, 5:, :] = -400.0
    goal = torch.zeros(1, 8, 8)
    goal[0, 0, 0] = 1.0
    with torch.inference_mode():
        log_policy, svf, _ = vi(reward, goal, torch.tensor([[7, 7]]), 0.05)
    assert vi.last_implementation == "torch" and vi.fused_fallbacks == 1 and log_policy is not None
    assert torch.allclose(svf.sum(dim=(2, 3)), torch.ones(1, 8), atol=1e-5)


def test_bad_arguments_raise_clear_errors():
    reward, goal = torch.zeros(1, 4, 4), torch.zeros(1, 4, 4)
    with pytest.raises(ValueError, match="start cells"):
        fused_vi.soft_vi_svf(reward, goal, torch.tensor([[4, 0]]), 3)
    with pytest.raises(ValueError, match="must be the same"):
        fused_vi.soft_vi_svf(reward, torch.zeros(1, 4, 5), torch.tensor([[0, 0]]), 3)
    with pytest.raises(ValueError, match="start cells"):
        fused_vi.soft_vi_svf(reward, goal, torch.tensor([[0, 0], [1, 1]]), 3)
    with pytest.raises(ValueError, match="finite reward: False"):
        fused_vi.soft_vi_svf(torch.full((1, 4, 4), float("nan")), goal, torch.tensor([[0, 0]]), 3)


def test_module_uses_the_kernel_only_without_log_policy_and_without_autograd():
    vi = SoftValueIteration(6, -8.0)
    reward, goal, start = -torch.rand(1, 6, 6), torch.zeros(1, 6, 6), torch.tensor([[5, 2]])
    goal[0, 0, 3] = 1.0
    with torch.no_grad():
        log_policy, _, _ = vi(reward, goal, start)
    assert vi.last_implementation == "torch" and log_policy is not None  # training / validation default
    vi.need_log_policy = False
    with torch.no_grad():
        log_policy, svf, _ = vi(reward, goal, start)
    assert vi.last_implementation == "fused" and log_policy is None
    trained = reward.clone().requires_grad_(True)
    log_policy, svf_grad, _ = vi(trained, goal, start)  # autograd needs the torch code whatever the flag
    assert log_policy is not None and svf_grad.requires_grad
    assert torch.allclose(svf, svf_grad.detach(), atol=1e-5)


def test_torch_backend_plans_with_the_kernel_and_reports_it():
    backend = TorchBackend()
    cfg = backend.bev_cfg
    bev = np.zeros((cfg.num_channels, cfg.height_px, cfg.width_px), np.uint8)
    bev[-1, :8, :] = 255  # the goal channel is the last one
    out = backend.infer(bev, np.zeros(len(STATE_NAMES), np.float32))
    assert out.details == {"soft_vi": "fused"} and out.route_svf is not None
