"""Pair each BEV frame with the perception and traffic-light frames it was drawn from (ROS-free).

bev_node names, in each frame's states, the stamps of the perception frame and the light frame it drew (see
``msg_adapters.bev.INPUT_STAMP_NAMES``). planner_node subscribes to those streams itself (the gate and the
hybrid forecasts need the objects, the red-light term the lights), and DDS does not order its topics against
each other: when the planner was busy, a frame's BEV can be handled before the perception message that came
with it. Taking "the newest frame not after the BEV's stamp" then gives the previous stamp's objects on some
runs and not on others, so the same replay planned differently under load (seen in CI: one plan of 40 differed).

So a frame waits here until the inputs it was drawn from are in, and is planned with exactly those: the plan
then depends on the inputs only, never on arrival order, and the gate checks the very objects the network saw.
The wait is bounded (``timeout_s``, wall time): a frame whose input was lost is planned with the newest one not
after its stamp, and says so. Frames are released in stamp order.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from vtt_ros.units import NS_PER_S

STREAMS = ("perception", "lights")


@dataclass
class PendingFrame:
    """A BEV frame (image + states, opaque here) waiting for the input frames it was drawn from."""

    stamp_ns: int
    payload: Any
    wanted_ns: dict[str, int]  # stream -> stamp of the frame bev_node drew (streams it drew none of: absent)
    arrived_ns: int  # monotonic wall time the frame arrived, ns


@dataclass
class ReleasedFrame:
    """A frame to plan now, with its inputs; ``missing`` names the streams planned without the drawn frame."""

    stamp_ns: int
    payload: Any
    inputs: dict[str, Any]  # stream -> its frame (None: none at all)
    missing: list[str] = field(default_factory=list)


class InputSync:
    """Keeps recent perception / light frames by stamp and the BEV frames waiting for theirs."""

    def __init__(self, timeout_s: float = 0.2, buffer: int = 20, max_pending: int = 8) -> None:
        self.timeout_s = timeout_s
        self.buffer = buffer
        self.max_pending = max_pending
        self.frames: dict[str, dict[int, Any]] = {stream: {} for stream in STREAMS}
        self.pending: list[PendingFrame] = []
        self.dropped = 0  # frames pushed out of a full pending queue (never planned)

    def clear(self) -> None:
        """Forget every input and waiting frame (the clock jumped: a new time line)."""
        for frames in self.frames.values():
            frames.clear()
        self.pending.clear()

    def add_input(self, stream: str, stamp_ns: int, frame: Any) -> None:
        """A perception or light frame arrived; the oldest beyond ``buffer`` are forgotten."""
        frames = self.frames[stream]
        frames[stamp_ns] = frame
        while len(frames) > self.buffer:
            frames.pop(min(frames))

    def add_frame(self, frame: PendingFrame) -> None:
        """A paired BEV frame arrived (queued in stamp order; the oldest goes when more than ``max_pending``)."""
        self.pending.append(frame)
        self.pending.sort(key=lambda f: f.stamp_ns)
        while len(self.pending) > self.max_pending:
            self.pending.pop(0)
            self.dropped += 1

    def newest_not_after(self, stream: str, stamp_ns: int) -> Any:
        """The newest frame of ``stream`` stamped at or before ``stamp_ns`` (None if none)."""
        frames = self.frames[stream]
        usable = [s for s in frames if s <= stamp_ns]
        return frames[max(usable)] if usable else None

    def _missing(self, frame: PendingFrame) -> list[str]:
        return [s for s, stamp in frame.wanted_ns.items() if stamp not in self.frames[s]]

    def _never_coming(self, frame: PendingFrame, missing: list[str]) -> bool:
        # One publisher per stream, reliable and in order: a newer frame of the stream is in, so the wanted
        # one was lost (or pushed out of the buffer) and waiting longer cannot bring it.
        return all(self.frames[s] and max(self.frames[s]) > frame.wanted_ns[s] for s in missing)

    def release(self, now_ns: int) -> list[ReleasedFrame]:
        """The frames to plan now, oldest first: those whose inputs are all in, and those that waited
        ``timeout_s`` or whose input can no longer come (planned with the newest frame not after their stamp).
        A frame still waiting holds back the newer ones, so plans keep their stamp order."""
        released = []
        while self.pending:
            frame = self.pending[0]
            missing = self._missing(frame)
            timed_out = now_ns - frame.arrived_ns > self.timeout_s * NS_PER_S
            if missing and not timed_out and not self._never_coming(frame, missing):
                break
            self.pending.pop(0)
            inputs = {s: (self.frames[s][frame.wanted_ns[s]] if s in frame.wanted_ns and s not in missing
                          else self.newest_not_after(s, frame.stamp_ns)) for s in STREAMS}
            released.append(ReleasedFrame(frame.stamp_ns, frame.payload, inputs, missing))
        return released
