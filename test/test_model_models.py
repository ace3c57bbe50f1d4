"""All model kinds: shapes at the default preset, input handling, gradient paths, overfitting, paper preset."""

from __future__ import annotations

import pytest
import torch

from vtt_ros.model import MODEL_KINDS, build_model, compute_losses, count_parameters, preset
from vtt_ros.model.synthetic import synthetic_batch

HAS_GRID = {"vtt": True, "vtn": True, "p2t": True, "bc": False}
HAS_COST = {"vtt": True, "vtn": True, "p2t": False, "bc": False}


pytestmark = pytest.mark.usefixtures("single_torch_thread")


@pytest.fixture(scope="module")
def default_batch():
    return synthetic_batch(preset("default"), 2, seed=0)


@pytest.mark.parametrize("kind", MODEL_KINDS)
def test_output_shapes_default_preset(kind, default_batch):
    torch.manual_seed(0)
    cfg = preset("default", kind=kind)
    model = build_model(cfg)
    out = model(default_batch["bev"], default_batch["states"])
    assert out.waypoints.shape == (2, 12, 4) and torch.isfinite(out.waypoints).all()
    assert (out.waypoints[..., 3] >= 0).all()
    if HAS_GRID[kind]:
        assert out.controls.shape == (2, 12, 2)
        assert (out.controls[..., 0].abs() <= 4.0).all() and (out.controls[..., 1].abs() <= 0.2).all()
        assert out.reward.shape == out.value.shape == (2, 32, 32) and (out.reward <= 0).all()
        assert out.log_policy.shape == (2, 24, 9, 32, 32) and out.svf.shape == (2, 24, 32, 32)
        assert torch.allclose(out.svf.sum(dim=(-2, -1)), torch.ones(2, 24), atol=1e-4)
    else:
        assert out.controls is None and out.svf is None and out.log_policy is None
    if HAS_COST[kind]:
        assert out.cost_logits.shape == (2, 12, 64, 64)
        assert ((out.cost_maps >= 0) & (out.cost_maps <= 1)).all()
    else:
        assert out.cost_logits is None and out.cost_maps is None
    losses = compute_losses(out, default_batch, cfg)
    assert torch.isfinite(losses["total"]) and losses["total"] > 0


def test_uint8_and_float_bev_give_the_same_output(default_batch):
    torch.manual_seed(0)
    model = build_model(preset("tiny")).eval()
    bev, states = default_batch["bev"], default_batch["states"]
    with torch.no_grad():
        a = model(bev, states).waypoints
        b = model(bev.float() / 255.0, states).waypoints
    assert torch.allclose(a, b, atol=1e-5)
    with pytest.raises(AssertionError):
        model(bev[:, :11], states)
    with pytest.raises(AssertionError):
        model(bev, states[:, :6])


@pytest.mark.parametrize("kind", ["vtt", "vtn", "p2t"])
def test_policy_nll_gradient_reaches_the_encoder_through_value_iteration(kind, default_batch):
    torch.manual_seed(0)
    cfg = preset("tiny", kind=kind, loss={"state_l1": 0, "control_l2": 0, "cost_focal": 0, "offroad": 0,
                                          "collision": 0})
    model = build_model(cfg)
    out = model(default_batch["bev"], default_batch["states"])
    losses = compute_losses(out, default_batch, cfg)
    assert losses["total"] == losses["policy_nll"] > 0
    losses["total"].backward()
    stem_grad = model.encoder.stem.layers[0].weight.grad
    assert stem_grad is not None and stem_grad.abs().sum() > 0 and torch.isfinite(stem_grad).all()


@pytest.mark.parametrize("kind", MODEL_KINDS)
def test_few_steps_overfit_one_batch(kind):
    torch.manual_seed(0)
    cfg = preset("tiny", kind=kind)
    batch = synthetic_batch(cfg, 4, seed=3)
    model = build_model(cfg)
    optimiser = torch.optim.Adam(model.parameters(), lr=3e-3)
    history = []
    for _ in range(12):
        losses = compute_losses(model(batch["bev"], batch["states"]), batch, cfg)
        optimiser.zero_grad()
        losses["total"].backward()
        optimiser.step()
        history.append(float(losses["total"].detach()))
    assert history[-1] < 0.75 * history[0], history
    assert all(torch.isfinite(p).all() for p in model.parameters())


def test_paper_preset_runs_on_a_512_bev():
    torch.manual_seed(0)
    cfg = preset("paper")
    model = build_model(cfg).eval()
    assert count_parameters(model) > 10 * count_parameters(build_model(preset("default")))
    bev = torch.zeros(1, 12, 512, 512, dtype=torch.uint8)
    bev[0, cfg.drivable_channel, :, 236:276] = 255
    bev[0, cfg.goal_channel, 0:16, 240:272] = 255
    with torch.no_grad():
        out = model(bev, torch.tensor([[8.0, 0.0, 0.0, 1.0, 0.0, 0.0, 60.0]]))
    assert out.waypoints.shape == (1, 12, 4) and out.cost_logits.shape == (1, 12, 128, 128)
    assert out.svf.shape == (1, 24, 32, 32) and torch.isfinite(out.waypoints).all()
    assert out.svf[0, -1, 0:2].sum() > 0.5  # flat-ish initial reward: most mass reaches the goal rows


@pytest.mark.parametrize("kind", MODEL_KINDS)
def test_every_parameter_gets_a_gradient(kind, default_batch):
    """No unused parameters: DDP works without find_unused_parameters."""
    torch.manual_seed(0)
    cfg = preset("tiny", kind=kind)
    model = build_model(cfg)
    compute_losses(model(default_batch["bev"], default_batch["states"]), default_batch, cfg)["total"].backward()
    missing = [name for name, p in model.named_parameters() if p.grad is None or not torch.isfinite(p.grad).all()]
    assert not missing
