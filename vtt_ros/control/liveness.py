"""Is the planner alive? A deadline on plan arrivals, checked every control tick (ROS-free).

The planner publishes one plan per BEV frame (10 Hz); when plans stop coming (planner or bev_node killed,
frozen, or starved of input) the controller must brake at once rather than track the last plan until it is
``max_path_age_s`` old. Arrival times are on the controller's clock (the ROS clock: under ``use_sim_time`` the
deadline stands still with the replay, like the command timer).

After a missed deadline the controller stays stopped until ``resume_plans`` consecutive plans have come on time
again: one stray plan from a dying planner does not restart the car.
"""

from __future__ import annotations

from dataclasses import dataclass

from vtt_ros.units import NS_PER_S


@dataclass
class LivenessConfig:
    """Deadline on /planning/trajectory arrivals."""

    plan_deadline_s: float = 0.25  # brake when no plan arrived for this long (2.5 planner periods at 10 Hz), s
    resume_plans: int = 2  # on-time plans needed after a missed deadline before tracking again

    def validate(self) -> None:
        if not self.plan_deadline_s > 0.0:
            raise ValueError(f"plan_deadline_s must be > 0, got {self.plan_deadline_s}")
        if self.resume_plans < 1:
            raise ValueError(f"resume_plans must be >= 1, got {self.resume_plans}")


class PlanLiveness:
    """Arrival bookkeeping: :meth:`received` per valid plan, :meth:`problem` per control tick."""

    def __init__(self, config: LivenessConfig | None = None) -> None:
        self.config = config or LivenessConfig()
        self.config.validate()
        self.reset()

    def reset(self) -> None:
        """Forget every arrival (start-up, clock jump): the next plans count as fresh."""
        self.last_arrival_ns: int | None = None
        self.stopped = False  # a deadline was missed and not enough on-time plans came since
        self._on_time = 0
        self.deadline_misses = 0

    def received(self, now_ns: int) -> None:
        """A valid plan arrived at ``now_ns`` (controller clock)."""
        deadline_ns = self.config.plan_deadline_s * NS_PER_S
        on_time = self.last_arrival_ns is not None and 0 <= now_ns - self.last_arrival_ns <= deadline_ns
        self._on_time = self._on_time + 1 if on_time else 1
        if self.stopped and self._on_time >= self.config.resume_plans:
            self.stopped = False
        self.last_arrival_ns = now_ns

    def problem(self, now_ns: int) -> str | None:
        """Why not to track (the deadline passed, or still recovering from that), or None.

        None before the first plan: "no valid trajectory" is the input check's business."""
        if self.last_arrival_ns is None:
            return None
        silent_s = (now_ns - self.last_arrival_ns) / NS_PER_S
        if silent_s > self.config.plan_deadline_s:
            if not self.stopped:
                self.deadline_misses += 1
            self.stopped, self._on_time = True, 0
            return f"plan deadline missed: no plan for {silent_s:.2f} s (deadline {self.config.plan_deadline_s} s)"
        if self.stopped:
            return f"plan deadline missed: waiting for {self.config.resume_plans} on-time plans"
        return None

    def silent_s(self, now_ns: int) -> float | None:
        """Seconds since the last plan (None before the first)."""
        return None if self.last_arrival_ns is None else (now_ns - self.last_arrival_ns) / NS_PER_S
