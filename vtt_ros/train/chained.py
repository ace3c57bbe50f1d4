"""A read-only concatenation of arrays along axis 0 that copies nothing until rows are read (ROS-free).

A DAgger aggregate's train split is the expert cache's train split plus the relabelled samples. Both parts are
memory-mapped stores (``vtt_ros.train.cache``); chaining them serves the aggregate without a second on-disk copy
of the expert split (about 15 GB for the 10 h set).
"""

from __future__ import annotations

from typing import Any

import numpy as np


class ChainedArray:
    """``np.concatenate(parts)`` for reading rows: ``a[i]``, ``a[[i, j, ...]]``, ``a[mask]``, ``a[i:j]`` (lazy),
    ``a[rows, ...rest]``, ``len``, ``shape``, ``dtype``; ``np.asarray(a)`` materialises the whole array.

    parts: arrays ``[n_k, ...]`` with the same trailing shape and dtype (e.g. ``np.load(..., mmap_mode="r")``).
    """

    def __init__(self, parts: list[Any]) -> None:
        if not parts:
            raise ValueError("ChainedArray needs at least one part")
        tail, dtype = tuple(parts[0].shape[1:]), np.dtype(parts[0].dtype)
        for part in parts[1:]:
            if tuple(part.shape[1:]) != tail or np.dtype(part.dtype) != dtype:
                raise ValueError(f"parts differ: {parts[0].shape} {dtype} and {part.shape} {part.dtype}")
        self.parts = list(parts)
        self._starts = np.cumsum([0] + [len(p) for p in parts])  # row where each part begins; last: the total
        self.dtype = dtype
        self.shape = (int(self._starts[-1]), *tail)
        self.ndim = len(self.shape)

    def __len__(self) -> int:
        return self.shape[0]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        whole = np.concatenate([np.asarray(p) for p in self.parts])
        return whole if dtype is None else whole.astype(dtype, copy=False)

    def __getitem__(self, index: Any) -> Any:
        rows, rest = (index[0], index[1:]) if isinstance(index, tuple) else (index, ())
        if isinstance(rows, slice) and not rest and rows.step in (None, 1):
            return self._slice(*rows.indices(len(self))[:2])
        picked = self._rows(rows)
        if not rest:
            return picked
        return picked[rest] if _one_row(rows) else picked[(slice(None), *rest)]

    def _slice(self, start: int, stop: int) -> ChainedArray:
        """Rows ``start:stop`` as a chain of views (nothing read)."""
        views = [p[max(start - lo, 0):max(min(stop, hi) - lo, 0)]
                 for p, lo, hi in zip(self.parts, self._starts[:-1], self._starts[1:], strict=True)]
        kept = [v for v in views if len(v)] or views[:1]
        return ChainedArray(kept)

    def _rows(self, rows: Any) -> np.ndarray:
        """Rows by integer, integer array, boolean mask or any slice (a copy, in the order asked)."""
        if _one_row(rows):
            i = int(rows)
            if not -len(self) <= i < len(self):
                raise IndexError(f"index {i} out of range for {len(self)} rows")
            i %= len(self)
            k = int(np.searchsorted(self._starts, i, side="right")) - 1
            return np.asarray(self.parts[k][i - self._starts[k]])
        if isinstance(rows, slice):
            wanted = np.arange(len(self))[rows]
        else:
            wanted = np.asarray(rows)
            if wanted.dtype == bool:
                if wanted.shape != (len(self),):
                    raise IndexError(f"boolean index of shape {wanted.shape} for {len(self)} rows")
                wanted = np.flatnonzero(wanted)
            wanted = wanted.astype(np.int64, copy=False)
            if wanted.size and (wanted.min() < -len(self) or wanted.max() >= len(self)):
                raise IndexError(f"index out of range for {len(self)} rows")
            wanted = wanted % max(len(self), 1)
        out = np.empty((len(wanted), *self.shape[1:]), self.dtype)
        part_of = np.searchsorted(self._starts, wanted, side="right") - 1
        for k in np.unique(part_of):
            at = np.flatnonzero(part_of == k)
            out[at] = self.parts[k][wanted[at] - self._starts[k]]
        return out


def _one_row(rows: Any) -> bool:
    """An integer row index (a slice is 0-d to numpy too)."""
    return np.ndim(rows) == 0 and not isinstance(rows, slice)
