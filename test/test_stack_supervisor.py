"""vtt-stack --isolated's supervisor (ROS-free): respawn with backoff and a limit, controller first."""

from __future__ import annotations

import pytest

from vtt_ros.nodes.stack import CONTROLLER, RespawnPolicy, Supervisor


class FakeProc:
    """A node process: alive until ``die(code)``; remembers the signals it got."""

    def __init__(self, name: str) -> None:
        self.name, self.code, self.signals = name, None, []

    def poll(self):
        return self.code

    def die(self, code: int = -9) -> None:
        self.code = code

    def send_signal(self, signum: int) -> None:
        self.signals.append(signum)
        self.code = 0

    def wait(self, timeout=None):
        return self.code

    def kill(self) -> None:
        self.code = -9


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def make(policy: RespawnPolicy):
    spawned: list[FakeProc] = []

    def spawn(name: str) -> FakeProc:
        spawned.append(FakeProc(name))
        return spawned[-1]

    clock, lines = Clock(), []
    sup = Supervisor(["bev_node", "planner_node", CONTROLLER], spawn, policy, log=lines.append, clock=clock)
    sup.start()
    return sup, spawned, clock, lines


def test_controller_starts_first_and_a_dead_node_is_restarted_after_the_delay():
    sup, spawned, clock, lines = make(RespawnPolicy(max_restarts=3, delay_s=0.25))
    assert [p.name for p in spawned] == [CONTROLLER, "bev_node", "planner_node"]
    planner = sup.children["planner_node"].proc
    planner.die(-9)
    assert sup.poll() is None and len(spawned) == 3  # not yet: the delay
    assert "planner_node exited with code -9; restarting in 0.25 s" in lines[-1]
    clock.t = 0.3
    assert sup.poll() is None
    assert spawned[-1].name == "planner_node" and sup.children["planner_node"].proc is spawned[-1]
    assert all(p.code is None for p in spawned if p is not planner)  # nobody else was touched


def test_backoff_doubles_up_to_the_limit_then_the_node_stays_down_and_the_controller_runs():
    sup, spawned, clock, lines = make(RespawnPolicy(max_restarts=3, delay_s=0.25, max_delay_s=0.6))
    delays = []
    for _ in range(3):
        sup.children["bev_node"].proc.die(1)
        sup.poll()
        delays.append(sup.children["bev_node"].restart_at - clock.t)
        clock.t += 1.0
        sup.poll()
    assert delays == pytest.approx([0.25, 0.5, 0.6])
    sup.children["bev_node"].proc.die(1)
    assert sup.poll() is None  # given up on bev_node; the stack (controller) keeps running
    assert "giving up" in lines[-1] and sup.children["bev_node"].proc is None
    assert sup.children[CONTROLLER].proc.poll() is None
    assert sup.stop() == 1  # Ctrl-C later: the code of the node that stayed down
    assert all(2 in p.signals for p in spawned if p.code == 0 and p.signals)


def test_several_dead_nodes_the_controller_is_restarted_first():
    sup, spawned, clock, _ = make(RespawnPolicy(delay_s=0.1))
    for child in sup.children.values():
        child.proc.die(-9)
    sup.poll()
    clock.t = 0.2
    sup.poll()
    assert [p.name for p in spawned[3:]] == [CONTROLLER, "bev_node", "planner_node"]


def test_a_controller_past_its_limit_stops_the_stack_with_its_code():
    sup, _spawned, clock, _ = make(RespawnPolicy(max_restarts=1, delay_s=0.1))
    sup.children[CONTROLLER].proc.die(3)
    sup.poll()
    clock.t = 0.2
    sup.poll()
    sup.children[CONTROLLER].proc.die(3)
    assert sup.poll() == 3


def test_a_node_that_stayed_up_long_enough_starts_counting_again():
    sup, _spawned, clock, _ = make(RespawnPolicy(max_restarts=1, delay_s=0.1, reset_after_s=5.0))
    sup.children["planner_node"].proc.die(1)
    sup.poll()
    clock.t = 0.2
    sup.poll()
    assert sup.children["planner_node"].restarts == 1
    clock.t = 10.0  # stable for 9.8 s
    sup.children["planner_node"].proc.die(1)
    sup.poll()
    assert sup.children["planner_node"].restart_at is not None  # restarted again, not given up


def test_stop_signals_every_running_node_and_returns_0():
    sup, spawned, _clock, _ = make(RespawnPolicy())
    assert sup.stop() == 0
    assert all(p.signals == [2] for p in spawned)


def test_respawn_options_are_parsed_and_checked():
    from vtt_ros.nodes.stack import build_args

    args, _rcl = build_args(["vtt-stack", "--isolated", "--respawn-max", "2", "--respawn-delay", "0.5"])
    assert (args.respawn_max, args.respawn_delay) == (2, 0.5)
    with pytest.raises(SystemExit):
        build_args(["vtt-stack", "--respawn-max", "-1"])
