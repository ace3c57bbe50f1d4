"""Object history: a time-indexed buffer of perception snapshots (ROS-free)."""

from __future__ import annotations

from collections import deque

from vtt_ros.scene import ObjectsFrame
from vtt_ros.units import NS_PER_S


class ObjectHistory:
    """Keeps perception snapshots for ``span_s`` (+ slack) and looks them up by age.

    ``add`` rejects out-of-order stamps so that a replayed or reordered message cannot rewrite the past.
    """

    def __init__(self, span_s: float, tolerance_s: float) -> None:
        self.span_ns = int((span_s + 2 * tolerance_s) * NS_PER_S)
        self.tolerance_ns = int(tolerance_s * NS_PER_S)
        self._frames: deque[ObjectsFrame] = deque()

    def __len__(self) -> int:
        return len(self._frames)

    @property
    def latest_stamp_ns(self) -> int | None:
        return self._frames[-1].stamp_ns if self._frames else None

    def add(self, frame: ObjectsFrame) -> str | None:
        """Append a snapshot; returns a reason string (and keeps the buffer unchanged) if it is out of order."""
        latest = self.latest_stamp_ns
        if latest is not None and frame.stamp_ns <= latest:
            return (f"out-of-order perception stamp {frame.stamp_ns} ns <= latest {latest} ns; "
                    "skipped")
        self._frames.append(frame)
        while self._frames and self._frames[0].stamp_ns < frame.stamp_ns - self.span_ns:
            self._frames.popleft()
        return None

    def clear(self) -> None:
        self._frames.clear()

    def at(self, stamp_ns: int) -> ObjectsFrame | None:
        """The snapshot nearest to ``stamp_ns`` if it is within the tolerance, else None."""
        best = min(self._frames, key=lambda f: abs(f.stamp_ns - stamp_ns), default=None)
        if best is None or abs(best.stamp_ns - stamp_ns) > self.tolerance_ns:
            return None
        return best

    def frames_for(self, now_ns: int, ages_s: list[float]) -> list[ObjectsFrame | None]:
        """One snapshot (or None when missing) per requested age, newest first."""
        return [self.at(now_ns - int(round(age * NS_PER_S))) for age in ages_s]
