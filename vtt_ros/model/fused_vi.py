"""Fused soft VI + SVF for inference: the compiled exponential-space kernel (``_soft_vi_kernel.c``).

The trick (why it beats the log-space recursion by ~25x): with deterministic 3x3 moves and a reward on states,
soft value iteration is *linear* in Z = exp(V / tau),

    Z^k(s) = g(s) B^k(s),  g = exp(r / tau),  B^k = box3x3(Z^{k+1}),      pi^k(a | s) = Z^{k+1}(T(s, a)) / B^k(s),

and, the 3x3 neighbourhood being symmetric, the SVF step is ``P^{k+1} = Z^{k+1} * box3x3(P^k / B^k)``, where
``P^{k+1} / B^{k+1} = g * box3x3(P^k / B^k)`` because ``Z^{k+1} / B^{k+1} = g``. A step is two separable box sums
and a few multiplies per cell: no exp, no log, no division, no 9-action tensor (the log-space version needs 9
exps per cell per step in the VI and 9 more in the SVF). Each Z^k is rescaled by the previous step's sum (pi
and the SVF do not see it; the log scales add up to V^0); double precision leaves a ~700 tau spread of values
per step. Beyond it a cell underflows to 0, which is *not* harmless (a path whose value underflowed can become
the best one a few steps later), so the kernel reports any on-grid underflow and :func:`soft_vi_svf` returns
``None``: callers then run the log-space torch implementation. The shipped model's values spread over ~250 at
the default tau = 1: on 38 cached frames none fell back at tau >= 0.5, 20 at tau 0.3, all at tau 0.1.

It runs only without autograd and without ``log_policy`` (the planner's use); training keeps the torch code.
``available()`` is False when the package was installed without a C compiler (the extension is optional).
"""

from __future__ import annotations

import ctypes
import importlib.util
import threading
from functools import lru_cache

import numpy as np
import torch

_KERNEL_MODULE = "vtt_ros.model._soft_vi_kernel"
_scratch = threading.local()  # per-thread scratch buffers (the planner may run in an executor thread)


@lru_cache(maxsize=1)
def _library() -> ctypes.CDLL | None:
    spec = importlib.util.find_spec(_KERNEL_MODULE)
    if spec is None or not spec.origin:
        return None
    lib = ctypes.CDLL(spec.origin)
    address = ctypes.c_void_p  # float32 / int64 / float64 buffers, passed as data_ptr() integers
    lib.vtt_soft_vi_svf.argtypes = [ctypes.c_int] * 4 + [address] * 3 + [ctypes.c_double] * 2 + [address] * 3
    lib.vtt_soft_vi_svf.restype = ctypes.c_int
    lib.vtt_soft_vi_scratch_doubles.argtypes = [ctypes.c_int] * 3
    lib.vtt_soft_vi_scratch_doubles.restype = ctypes.c_size_t
    return lib


def available() -> bool:
    """True when the compiled kernel is installed."""
    return _library() is not None


def _scratch_address(lib: ctypes.CDLL, h: int, w: int, horizon: int) -> int:
    """Address of this thread's scratch buffer for the shape (allocated zero-filled once: the kernel relies on,
    and keeps, zero padding borders)."""
    cache = getattr(_scratch, "buffers", None)
    if cache is None:
        cache = _scratch.buffers = {}
    entry = cache.get((h, w, horizon))
    if entry is None:
        buffer = np.zeros(lib.vtt_soft_vi_scratch_doubles(h, w, horizon), np.float64)
        entry = cache[(h, w, horizon)] = (buffer, buffer.ctypes.data)
    return entry[1]


def _as_buffer(tensor: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """``tensor`` itself when it already is a contiguous ``dtype`` buffer (the planner's case: each torch op
    skipped is a few microseconds, tens when the interpreter's caches are cold after the encoder), else a copy."""
    if tensor.dtype == dtype and tensor.is_contiguous():
        return tensor
    return tensor.detach().to(dtype).contiguous()


def soft_vi_svf(reward: torch.Tensor, goal: torch.Tensor, start_cell: torch.Tensor, horizon: int,
                goal_miss_value: float = -50.0, temperature: float = 1.0,
                with_value: bool = True) -> tuple[torch.Tensor, torch.Tensor | None] | None:
    """Soft VI + SVF of ``value_iteration.soft_vi_svf_inference`` without ``log_policy``.

    Args:
        reward, goal: ``[B, H, W]`` (CPU; any float dtype, computed in float64).
        start_cell: long ``[B, 2]`` (row, col) on the grid.
        horizon: K >= 1. goal_miss_value, temperature: as in ``soft_value_iteration``.
        with_value: also return V^0 (without it the kernel skips one log per cell).

    Returns:
        (svf ``[B, K, H, W]``, value ``[B, H, W]`` or None) float32, or ``None`` when the kernel is not
        installed, the tensors are not on the CPU, or an underflow makes the result unusable (run the torch
        version).

    Raises:
        ValueError: mismatched shapes, a start cell off the grid, a temperature <= 0 or a non-finite reward.
    """
    lib = _library()
    if lib is None or reward.device.type != "cpu":
        return None
    if reward.dim() != 3 or goal.shape != reward.shape or start_cell.shape != (reward.shape[0], 2):
        # the kernel indexes raw buffers: a shape mismatch must stop here, not read past them
        raise ValueError(f"soft VI kernel: reward {tuple(reward.shape)} / goal {tuple(goal.shape)} must be the "
                         f"same [B, H, W], start cells {tuple(start_cell.shape)} [B, 2]")
    b, h, w = reward.shape
    reward32, goal32 = _as_buffer(reward, torch.float32), _as_buffer(goal, torch.float32)
    starts = _as_buffer(start_cell, torch.int64)
    svf = torch.empty(b, horizon, h, w, dtype=torch.float32)
    value = torch.empty(b, h, w, dtype=torch.float32) if with_value else None
    status = lib.vtt_soft_vi_svf(b, h, w, horizon, reward32.data_ptr(), goal32.data_ptr(), starts.data_ptr(),
                                 float(goal_miss_value), float(temperature), svf.data_ptr(),
                                 value.data_ptr() if value is not None else None,
                                 _scratch_address(lib, h, w, horizon))
    if status == 2:
        raise ValueError(f"soft VI kernel: bad arguments (start cells {starts.tolist()} on a {h} x {w} grid, "
                         f"temperature {temperature}, finite reward: {bool(torch.isfinite(reward32).all())})")
    return (svf, value) if status == 0 else None
