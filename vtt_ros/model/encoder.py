"""BEV encoders (conv patch stem + transformer, or CNN) and the dynamic-state embedding.

Both encoders map a BEV ``[B, C, H, W]`` to a token grid ``[B, N, D]`` with N = (H / patch) * (W / patch),
row-major over the token grid, so every head can use either (VTT vs VTN differ only here).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import nn

from vtt_ros.model.config import ModelConfig


def normalize_bev(bev: torch.Tensor) -> torch.Tensor:
    """``uint8`` rasters (0..255) -> float in 0..1; floating rasters are taken as already in 0..1."""
    if bev.dtype == torch.uint8:
        return bev.float().div_(255.0)  # in place: one float buffer, not two (paper frame: 11 -> 3 ms)
    if not bev.is_floating_point():
        raise TypeError(f"BEV must be uint8 or floating point, got {bev.dtype}")
    return bev


def _group_norm(channels: int) -> nn.GroupNorm:
    return nn.GroupNorm(min(8, channels), channels)


class PatchStem(nn.Module):
    """log2(patch) stride-2 3x3 convs (GroupNorm + GELU): ``[B, C, H, W]`` -> ``[B, D, H/p, W/p]``."""

    def __init__(self, in_channels: int, embed_dim: int, patch_px: int) -> None:
        super().__init__()
        n_down = int(math.log2(patch_px))
        widths = [max(16, embed_dim >> (n_down - 1 - i)) for i in range(n_down)]
        widths[-1] = embed_dim
        layers: list[nn.Module] = []
        c_in = in_channels
        for c_out in widths:
            layers += [nn.Conv2d(c_in, c_out, 3, stride=2, padding=1), _group_norm(c_out), nn.GELU()]
            c_in = c_out
        self.layers = nn.Sequential(*layers)

    def forward(self, bev: torch.Tensor) -> torch.Tensor:
        return self.layers(bev)


class ResidualBlock(nn.Module):
    """3x3 conv - GN - GELU - 3x3 conv - GN, plus identity."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.body = nn.Sequential(nn.Conv2d(channels, channels, 3, padding=1), _group_norm(channels), nn.GELU(),
                                  nn.Conv2d(channels, channels, 3, padding=1), _group_norm(channels))
        self.act = nn.GELU()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(x + self.body(x))


def multi_head_attention(query: torch.Tensor, key: torch.Tensor, value: torch.Tensor, heads: int) -> torch.Tensor:
    """Scaled dot-product attention of ``[B, N, D]`` projections split into ``heads`` heads -> ``[B, N, D]``."""
    b, n, d = query.shape

    def split(t: torch.Tensor) -> torch.Tensor:
        return t.view(b, t.shape[1], heads, d // heads).transpose(1, 2)

    return F.scaled_dot_product_attention(split(query), split(key), split(value)).transpose(1, 2).reshape(b, n, d)


def encoder_layer_inference(layer: nn.TransformerEncoderLayer, x: torch.Tensor,
                            attention: Callable[..., torch.Tensor] = multi_head_attention) -> torch.Tensor:
    """``layer(x)`` of a pre-norm GELU ``TransformerEncoderLayer`` in eval mode (no dropout, no mask), with the
    attention as one ``F.scaled_dot_product_attention`` call (or ``attention(q, k, v, heads)``: the ONNX export
    swaps in onnxruntime's fused ``MultiHeadAttention``).

    Same weights and maths; it exists for speed: torch's fused encoder-layer path materialises the
    ``[B, heads, N, N]`` attention matrix (N = 1024 tokens at the paper size: 32 MB per layer), SDPA's CPU
    flash kernel does not (paper size, 1 thread: 42 -> 27 ms per layer). ``x [B, N, D]`` -> ``[B, N, D]``.
    """
    attn = layer.self_attn
    query, key, value = F.linear(layer.norm1(x), attn.in_proj_weight, attn.in_proj_bias).chunk(3, dim=-1)
    x = x + attn.out_proj(attention(query, key, value, attn.num_heads))
    return x + layer.linear2(F.gelu(layer.linear1(layer.norm2(x))))


class BevEncoder(nn.Module):
    """BEV -> tokens ``[B, N, D]``. ``backbone='transformer'`` (VTT) or ``'cnn'`` (VTN / P2T).

    Transformer: patch stem, learned 2-D position embedding, ``depth`` pre-norm encoder layers, final LayerNorm.
    In eval mode the layers run as :func:`encoder_layer_inference` (same maths, fused attention); in training
    ``nn.TransformerEncoder`` (dropout).
    CNN: the same stem and position embedding, then ``depth`` residual conv blocks at token resolution.
    """

    def __init__(self, cfg: ModelConfig, backbone: str) -> None:
        super().__init__()
        if backbone not in ("transformer", "cnn"):
            raise ValueError(f"unknown encoder backbone '{backbone}'")
        self.backbone = backbone
        self.in_channels = cfg.in_channels
        grid = cfg.token_grid
        self.grid_hw = (grid.height, grid.width)
        d = cfg.embed_dim
        self.stem = PatchStem(cfg.in_channels, d, cfg.patch_px)
        self.attention: Callable[..., torch.Tensor] = multi_head_attention  # eval-mode attention (see above)
        self.pos_embed = nn.Parameter(torch.zeros(1, d, grid.height, grid.width))
        nn.init.trunc_normal_(self.pos_embed, std=0.02)
        if backbone == "transformer":
            layer = nn.TransformerEncoderLayer(d, cfg.num_heads, int(d * cfg.mlp_ratio), cfg.dropout,
                                               activation="gelu", batch_first=True, norm_first=True)
            self.body = nn.TransformerEncoder(layer, cfg.depth, norm=nn.LayerNorm(d), enable_nested_tensor=False)
        else:
            self.body = nn.Sequential(*[ResidualBlock(d) for _ in range(cfg.depth)])

    def forward(self, bev: torch.Tensor) -> torch.Tensor:
        """``bev [B, C, H, W]`` (0..1) -> tokens ``[B, N, D]``."""
        assert bev.dim() == 4 and bev.shape[1] == self.in_channels, bev.shape
        x = self.stem(bev) + self.pos_embed
        assert x.shape[-2:] == self.grid_hw, (x.shape, self.grid_hw)
        if self.backbone == "cnn":
            return self.body(x).flatten(2).transpose(1, 2)
        tokens = x.flatten(2).transpose(1, 2)
        if self.training:
            return self.body(tokens)
        for layer in self.body.layers:
            tokens = encoder_layer_inference(layer, tokens, self.attention)
        return self.body.norm(tokens)


class StateEmbedding(nn.Module):
    """Dynamic states ``[B, S]`` (divided by ``cfg.state_scale``) -> ``[B, D]`` with a 2-layer MLP."""

    def __init__(self, cfg: ModelConfig, out_dim: int) -> None:
        super().__init__()
        self.register_buffer("scale", torch.tensor(cfg.state_scale, dtype=torch.float32), persistent=False)
        self.mlp = nn.Sequential(nn.Linear(cfg.state_dim, out_dim), nn.GELU(), nn.Linear(out_dim, out_dim))

    def forward(self, states: torch.Tensor) -> torch.Tensor:
        assert states.dim() == 2 and states.shape[1] == self.scale.shape[0], states.shape
        return self.mlp(states.float() / self.scale)
