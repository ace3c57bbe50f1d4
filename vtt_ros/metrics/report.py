"""Summary tables of scored planners side by side: Markdown and CSV, and ``metrics.json`` (ROS-free).

Input: ``{planner name: score(...) dict}`` (:func:`vtt_ros.metrics.score.score`), optionally with the open-loop
Table-I metrics of each planner (:func:`vtt_ros.metrics.open_loop.open_loop_metrics`) under ``"open_loop"`` or in
the separate ``open_loop`` argument.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from vtt_ros.metrics.closed_loop import SCENARIO_TYPES

# (key in the summary, column header, number format)
CLOSED_LOOP_COLUMNS = (
    ("episodes", "routes", "{:d}"),
    ("driving_score_pct", "DS %", "{:.1f}"),
    ("route_completion_pct", "RC %", "{:.1f}"),
    ("progress_pct", "progress at expert time %", "{:.1f}"),
    ("infraction_penalty", "IP", "{:.3f}"),
    ("collisions_pedestrian_per_km", "ped col/km", "{:.3f}"),
    ("collisions_vehicle_per_km", "veh col/km", "{:.3f}"),
    ("collisions_static_per_km", "stat col/km", "{:.3f}"),
    ("collisions_per_route", "col/route", "{:.2f}"),
    ("red_lights_per_km", "red/km", "{:.3f}"),
    ("off_road_end_pct", "off-road end %", "{:.1f}"),
    ("blocked_end_pct", "blocked end %", "{:.1f}"),
    ("offroad_time_pct", "off-road time %", "{:.2f}"),
    ("speeding_time_pct", "speeding %", "{:.1f}"),
    ("free_road_speed_pct", "free-road speed % of limit", "{:.0f}"),
    ("mean_max_abs_lon_accel_mps2", "max a_lon m/s2", "{:.2f}"),
    ("mean_max_abs_lon_jerk_mps3", "max jerk m/s3", "{:.2f}"),
    ("mean_max_abs_lat_accel_mps2", "max a_lat m/s2", "{:.2f}"),
    ("comfortable_pct", "comfortable %", "{:.0f}"),
    ("safe_stop_frames_pct", "safe-stop frames %", "{:.1f}"),
)
OPEN_LOOP_COLUMNS = (
    ("svf_diff_pct", "SVF diff %", "{:.2f}"),
    ("ade_3s_m", "ADE 3s m", "{:.2f}"),
    ("ade_6s_m", "ADE 6s m", "{:.2f}"),
    ("fde_3s_m", "FDE 3s m", "{:.2f}"),
    ("fde_6s_m", "FDE 6s m", "{:.2f}"),
    ("crash_rate_3s_pct", "crash 3s %", "{:.2f}"),
    ("crash_rate_6s_pct", "crash 6s %", "{:.2f}"),
    ("offroad_rate_3s_pct", "off-road 3s %", "{:.2f}"),
    ("offroad_rate_6s_pct", "off-road 6s %", "{:.2f}"),
    ("safe_stop_frames_pct", "safe-stop frames %", "{:.1f}"),
    ("right_turn_bulge_p95_m", "right-turn bulge p95 m", "{:.2f}"),
    ("left_turn_bulge_p95_m", "left-turn bulge p95 m", "{:.2f}"),
)


def summary_rows(scored: Mapping[str, Mapping[str, Any]],
                 open_loop: Mapping[str, Mapping[str, float]] | None = None) -> tuple[list[str], list[list[Any]]]:
    """Header and one row of raw values per planner: closed-loop columns, then the open-loop columns any has."""
    merged = {name: dict(result.get("open_loop", {}), **(open_loop or {}).get(name, {}))
              for name, result in scored.items()}
    ol_cols = [c for c in OPEN_LOOP_COLUMNS if any(c[0] in m for m in merged.values())]
    header = ["planner"] + [c[1] for c in CLOSED_LOOP_COLUMNS] + [c[1] for c in ol_cols]
    rows = []
    for name, result in scored.items():
        overall = result.get("overall", {})
        rows.append([name] + [overall.get(c[0]) for c in CLOSED_LOOP_COLUMNS]
                    + [merged[name].get(c[0]) for c in ol_cols])
    return header, rows


def scenario_rows(scored: Mapping[str, Mapping[str, Any]],
                  key: str = "driving_score_pct") -> tuple[list[str], list[list[Any]]]:
    """Header and per-planner rows of one summary ``key`` per scenario type (the paper's types first), plus 'all'."""
    present = {s for result in scored.values() for s in result.get("per_scenario", {})}
    types = [s for s in SCENARIO_TYPES if s in present] + sorted(present - set(SCENARIO_TYPES))
    header = ["planner", *types, "all"]
    rows = [[name] + [result.get("per_scenario", {}).get(s, {}).get(key) for s in types]
            + [result.get("overall", {}).get(key)] for name, result in scored.items()]
    return header, rows


def markdown_table(header: list[str], rows: list[list[Any]], formats: Mapping[str, str] | None = None) -> str:
    """A GitHub-flavoured Markdown table; None / NaN print as '-'."""
    formats = formats or {}
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] + ["---:"] * (len(header) - 1)) + "|"]
    for row in rows:
        cells = [_cell(value, formats.get(col, "{:.2f}")) for col, value in zip(header, row, strict=True)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def csv_table(header: list[str], rows: list[list[Any]]) -> str:
    """CSV text with raw (unformatted) values; None is an empty cell."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([["" if v is None else v for v in row] for row in rows])
    return buf.getvalue()


def summary_markdown(scored: Mapping[str, Mapping[str, Any]],
                     open_loop: Mapping[str, Mapping[str, float]] | None = None) -> str:
    """The main table and the per-scenario DS table, as Markdown."""
    header, rows = summary_rows(scored, open_loop)
    formats = {c[1]: c[2] for c in CLOSED_LOOP_COLUMNS + OPEN_LOOP_COLUMNS}
    s_header, s_rows = scenario_rows(scored)
    return ("## Closed loop\n\n" + markdown_table(header, rows, formats)
            + "\n## Driving score per scenario type (%)\n\n" + markdown_table(s_header, s_rows, {}))


def write_report(out_dir: Path, scored: Mapping[str, Mapping[str, Any]],
                 open_loop: Mapping[str, Mapping[str, float]] | None = None) -> dict[str, Path]:
    """Write ``metrics.json``, ``summary.md``, ``summary.csv`` and ``scenarios.csv``; return their paths by name."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    payload = {name: dict(result, open_loop=dict(result.get("open_loop", {}), **(open_loop or {}).get(name, {})))
               for name, result in scored.items()}
    paths = {name: out_dir / name for name in ("metrics.json", "summary.md", "summary.csv", "scenarios.csv")}
    paths["metrics.json"].write_text(json.dumps(_json_safe(payload), indent=2, sort_keys=False) + "\n")
    paths["summary.md"].write_text(summary_markdown(scored, open_loop))
    paths["summary.csv"].write_text(csv_table(*summary_rows(scored, open_loop)))
    paths["scenarios.csv"].write_text(csv_table(*scenario_rows(scored)))
    return paths


def _cell(value: Any, fmt: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, str):
        return value
    if fmt == "{:d}":
        return str(int(value))
    return fmt.format(float(value))


def _json_safe(value: Any) -> Any:
    """NaN / inf become None (strict JSON), tuples lists, numpy scalars Python numbers."""
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, str):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
