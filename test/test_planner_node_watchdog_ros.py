"""planner_node's BEV watchdog (on by default): a frame, then none -> stop plans along the last plan and an ERROR in
/diagnostics. In its own module: no other planner_node may run on the domain meanwhile."""

from __future__ import annotations

import time

from ros_helpers import spin_until, start_node, stop
from test_planner_node_hybrid_ros import ROAD, ROOT, ROUTE, F, HybridClient, frame

import msg_adapters as ma
from msg_adapters.diagnostics import diagnostics_to_health


def test_when_bev_frames_stop_the_planner_publishes_stop_plans_and_says_why(tmp_path):
    """The BEV watchdog (on by default): a frame, then none -> stop plans along it, ERROR in /diagnostics."""
    proc = start_node("vtt_ros.nodes.planner_node", {"backend": "rules", "liveness.frame_deadline_s": 0.3},
                      tmp_path / "planner.log", ROOT / "params" / "bev_fast.yaml")
    client = HybridClient()
    try:
        client.map_pub.publish(ma.lane_map_to_markers(ROAD, 10**9, F))
        client.route_pub.publish(ma.route_to_path(ROUTE, F))
        deadline = time.monotonic() + 60.0
        while not client.paths and time.monotonic() < deadline:  # until the node is up: then no more frames
            stamp = time.time_ns()  # the node runs on the wall clock here
            image, states = frame(stamp, ROAD)
            client.bev_pub.publish(image)
            client.states_pub.publish(states)
            spin_until(client.ex, lambda: bool(client.paths), 0.5)
        assert client.paths, "planner_node never answered"
        def stops() -> list:  # the real plans drive on at ~8 m/s; the watchdog's stop plans end standing
            plans = [ma.trajectory_from_path(p) for p in client.paths]
            return [p for p in plans if p.speed_mps[-1] <= 0.01]
        assert spin_until(client.ex, lambda: len(stops()) >= 3, 10.0), \
            [(p.stamp_ns, p.speed_mps[-1]) for p in map(ma.trajectory_from_path, client.paths)]
        stamps = [s.stamp_ns for s in stops()]
        assert stamps == sorted(stamps) and min(stamps) > max(ma.trajectory_from_path(p).stamp_ns
                                                              for p in client.paths[:1])
        reasons = [diagnostics_to_health(d)[0] for d in client.diags]
        assert any(r.level == 2 and "no BEV frame" in r.message for r in reasons), [r.message for r in reasons]
    finally:
        client.close()
        stop(proc)
