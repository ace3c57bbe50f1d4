"""Evaluation figures are valid PNGs; the summary tables and metrics.json carry the scored values."""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np
import pytest

from vtt_ros import examples as ex
from vtt_ros.bev import BevRasterizer, BevScene, PreparedMap, bev_preset
from vtt_ros.metrics.closed_loop import ClosedLoopEpisode, evaluate_episode
from vtt_ros.metrics.figures import episode_figure, frame_figure, scenario_bars
from vtt_ros.metrics.report import csv_table, scenario_rows, summary_markdown, summary_rows, write_report
from vtt_ros.metrics.score import score
from vtt_ros.planning.backends import BackendOutput
from vtt_ros.scene import EgoState, LightState

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
CFG = bev_preset("fast")
T = 0.5 * np.arange(1, 13)


def _episode(name, types, speed_mps, duration_s=20.0):
    m_map, route = ex.intersection_map(), ex.left_turn_route()
    t = 0.1 * np.arange(int(duration_s / 0.1) + 1)
    y = -40.0 + speed_mps * t
    ego = [EgoState(int(round(k * 1e8)), ex.LANE_W_M / 2, float(v), math.pi / 2, speed_mps) for k, v in enumerate(y)]
    lights = [ex.lights(e.stamp_ns, LightState.RED) for e in ego]
    return ClosedLoopEpisode(name, ego, route, m_map, [], lights, types)


@pytest.fixture(scope="module")
def scored():
    fast = [evaluate_episode(_episode(f"f{k}", ("cruise", "left_turn"), 8.0)) for k in range(2)]  # runs the red
    slow = [evaluate_episode(_episode("s", ("cruise",), 1.0))]
    return {"runs_red": score(fast), "slow": score(slow)}


def _is_png(path):
    data = path.read_bytes()
    return data[:8] == PNG_MAGIC and len(data) > 1000


def test_frame_figure_with_cost_maps_svf_plan_and_expert(tmp_path):
    ego = ex.ego_approaching()
    scene = BevScene(ego=ego, lane_map=PreparedMap(ex.intersection_map()), route=ex.left_turn_route(),
                     lights=ex.lights(ego.stamp_ns), object_frames=[ex.traffic(ego.stamp_ns, 0.0)])
    raster = BevRasterizer(CFG).rasterize(scene)
    plan = np.stack([8.0 * T, 0.05 * T ** 2, 0.01 * T, np.full_like(T, 8.0)], axis=1)
    stride = 4
    h, w = CFG.height_px // stride, CFG.width_px // stride
    rng = np.random.default_rng(0)
    out = BackendOutput(plan, cost_maps=rng.random((12, h, w)), route_svf=rng.random((h // 2, w // 2)),
                        grid_stride_px=stride, svf_stride_px=2 * stride)
    path = frame_figure(tmp_path / "frame.png", raster, CFG, out, expert_ego=plan * [1.0, 0.0, 0.0, 1.0], title="t")
    assert path == tmp_path / "frame.png" and _is_png(path)
    bare = frame_figure(tmp_path / "bare.png", raster, CFG)  # no plan, no cost maps: still a figure
    assert _is_png(bare)


def test_scenario_bars_and_episode_figure(tmp_path, scored):
    assert _is_png(scenario_bars(tmp_path / "ds.png", scored))
    ep = _episode("e", ("cruise",), 8.0)
    assert _is_png(episode_figure(tmp_path / "sub" / "ep.png", ep, evaluate_episode(ep)))


def test_summary_tables_side_by_side(scored):
    header, rows = summary_rows(scored, {"runs_red": {"ade_3s_m": 1.4, "fde_6s_m": 3.35}})
    assert header[:3] == ["planner", "routes", "DS %"] and "ADE 3s m" in header and "FDE 6s m" in header
    assert "SVF diff %" not in header  # only the open-loop columns some planner has
    assert [r[0] for r in rows] == ["runs_red", "slow"]
    ds = rows[0][header.index("DS %")]
    assert ds == pytest.approx(scored["runs_red"]["overall"]["driving_score_pct"])
    assert rows[1][header.index("ADE 3s m")] is None
    text = summary_markdown(scored, {"runs_red": {"ade_3s_m": 1.4}})
    assert f"| runs_red | 2 | {ds:.1f} |" in text and "## Driving score per scenario type" in text
    s_header, s_rows = scenario_rows(scored)
    assert s_header == ["planner", "cruise", "left_turn", "all"]
    assert s_rows[1][2] is None  # 'slow' has no left turn
    parsed = list(csv.reader(io.StringIO(csv_table(header, rows))))
    assert parsed[0] == header and float(parsed[1][2]) == pytest.approx(ds)


def test_write_report_metrics_json_is_strict_json(tmp_path, scored):
    paths = write_report(tmp_path, scored, {"slow": {"svf_diff_pct": 0.7}})
    assert all(p.exists() for p in paths.values())

    def no_constants(name):
        raise AssertionError(f"non-finite value {name} in metrics.json")

    data = json.loads(paths["metrics.json"].read_text(), parse_constant=no_constants)
    assert data["slow"]["open_loop"]["svf_diff_pct"] == 0.7
    assert data["runs_red"]["overall"]["red_lights"] == 2
    assert data["runs_red"]["episodes"][0]["red_light_events"][0]["stop_line_id"] == 201


def test_figures_carry_a_start_marker_direction_arrows_and_a_cost_colour_bar(tmp_path, monkeypatch):
    from matplotlib.quiver import Quiver

    import vtt_ros.metrics.figures as figures

    saved = []
    real_save = figures._save
    monkeypatch.setattr(figures, "_save", lambda fig, path, dpi: saved.append(fig) or real_save(fig, path, dpi))
    ep = _episode("e", ("cruise",), 8.0)
    episode_figure(tmp_path / "ep.png", ep, evaluate_episode(ep))
    ax = saved[-1].axes[0]
    assert "start" in [line.get_label() for line in ax.get_lines()]
    assert any(isinstance(c, Quiver) for c in ax.collections)  # which way the ego drove
    stride = 4
    h, w = CFG.height_px // stride, CFG.width_px // stride
    out = BackendOutput(np.zeros((12, 4)), cost_maps=np.random.default_rng(1).random((12, h, w)),
                        route_svf=np.zeros((h, w)), grid_stride_px=stride, svf_stride_px=stride)
    raster = BevRasterizer(CFG).rasterize(BevScene(ego=ex.ego_approaching(),
                                                   lane_map=PreparedMap(ex.intersection_map())))
    frame_figure(tmp_path / "frame.png", raster, CFG, out)
    labels = [a.get_ylabel() for a in saved[-1].axes]
    assert "cost (0..1)" in labels and len(saved[-1].axes) == 3 + 12 + 1  # panels, thumbnails, one colour bar


def test_frame_figure_draws_the_hybrid_candidates_coloured_by_score_and_the_winner(tmp_path, monkeypatch):
    import vtt_ros.metrics.figures as figures

    saved = []
    real_save = figures._save
    monkeypatch.setattr(figures, "_save", lambda fig, path, dpi: saved.append(fig) or real_save(fig, path, dpi))
    raster = BevRasterizer(CFG).rasterize(BevScene(ego=ex.ego_approaching(),
                                                   lane_map=PreparedMap(ex.intersection_map())))
    trajs = np.stack([np.stack([v * T, 0.0 * T, 0.0 * T, np.full_like(T, v)], axis=1) for v in (2.0, 5.0, 8.0)])
    candidates = figures.Candidates(trajs, np.array([0.2, 0.9, 0.5]), winner=1)
    path = frame_figure(tmp_path / "frame.png", raster, CFG, candidates=candidates)
    assert _is_png(path)
    bev = saved[-1].axes[0]
    winner = [line for line in bev.get_lines() if line.get_label().startswith("hybrid winner")]
    assert len(winner) == 1 and winner[0].get_linewidth() > 2.0
    np.testing.assert_allclose(winner[0].get_xydata()[1:], figures.ego_to_pixel(trajs[1, :, :2], CFG))
    assert len(bev.get_lines()) == 3  # two losers + the winner (no plan, no expert given)
