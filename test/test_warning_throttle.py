"""WarningThrottle: one log line per kind of warning and period; numbers never make a new kind."""

from __future__ import annotations

from vtt_ros.nodes.common import WarningThrottle, throttle_key


class _Logger:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def warning(self, text: str) -> None:
        self.lines.append(text)


class _Node:
    def __init__(self) -> None:
        self.logger = _Logger()

    def get_logger(self) -> _Logger:
        return self.logger


def test_key_strips_every_number():
    assert throttle_key("trajectory is stamped 12.34 s in the future") == \
        throttle_key("trajectory is stamped 0.61 s in the future")
    assert throttle_key("out-of-order odometry stamp 1700000000123 ns <= 17 ns") == \
        "out-of-order odometry stamp # ns <= # ns"
    assert throttle_key("age -1.5e-3 s") == "age # s"
    assert throttle_key("map rejected") != throttle_key("route rejected")


def test_a_changing_number_does_not_defeat_the_throttle_also_with_an_explicit_kind():
    node = _Node()
    warn = WarningThrottle(node, period_s=60.0)
    for k in range(20):
        warn(f"brake: trajectory is stamped {k * 0.05:.2f} s in the future",
             f"brake:trajectory is stamped {k * 0.05:.2f} s in the future")
        warn(f"odometry is stale: {k * 0.1:.2f} s old")
    warn("map rejected: no lanes")
    warn(None)
    warn("")
    assert len(node.logger.lines) == 3
    assert node.logger.lines[0].startswith("brake: trajectory is stamped 0.00")


def test_the_same_kind_is_logged_again_after_the_period():
    node = _Node()
    warn = WarningThrottle(node, period_s=0.0)
    warn("odometry is stale: 1.0 s old")
    warn("odometry is stale: 2.0 s old")
    assert len(node.logger.lines) == 2
