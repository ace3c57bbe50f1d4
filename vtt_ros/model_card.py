"""Evaluate checkpoints on the held-out (test-map) split and write the model card of the shipped checkpoint.

Run: ``python -m vtt_ros.model_card --checkpoints out/train/vtt_default/best.pt out/train/vtn_default/best.pt
... --cache data/cache_fast --out vtt_ros/resources/MODEL_CARD.md`` (ROS-free; the cache holds the samples).
``--dagger-table out/dagger/eval/table.json [--dagger-notes NOTES.md]`` adds the closed-loop DAgger section
(alone, without ``--checkpoints``, it only rewrites that section of an existing card). ``--equal-budget
out/equal_budget/equal_budget.json [LONGER.json ...]`` (re)writes the equal-budget Table I section and the JSON's
``equal_budget`` rows of an existing card (``python -m vtt_ros.train_equal_budget``; nothing is re-evaluated;
further files, e.g. the leading models at a longer budget, become subsections).

An entry point above both ``vtt_ros.train`` and ``vtt_ros.dagger`` (the card has a section of each), so neither
package imports the other's reporting code.
"""

from __future__ import annotations

import argparse
import json
import platform
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from vtt_ros.bev import BevConfig, bev_preset
from vtt_ros.dagger.evaluate import markdown as dagger_markdown
from vtt_ros.metrics.open_loop import open_loop_metrics
from vtt_ros.metrics.report import OPEN_LOOP_COLUMNS, markdown_table
from vtt_ros.metrics.turns import turn_bulge_metrics
from vtt_ros.train.cache import load_split, read_index
from vtt_ros.train.checkpoint import load_model
from vtt_ros.train.dataset import SampleDataset, unpack_occupancy

BATCH = 32
EVAL_CHUNK = 2048  # samples scored at a time (BEV, occupancy, cost maps: about 2.5 GB at the fast preset)


def evaluate_checkpoint(path: Path, cache: Path, split: str,
                        chunk: int = EVAL_CHUNK) -> tuple[dict[str, float], dict[str, Any]]:
    """Open-loop metrics of one checkpoint on the unperturbed samples of ``split``.

    Scored ``chunk`` samples at a time (BEV, unpacked occupancy and cost maps of one chunk in memory: a whole
    20-map held-out set would need some 24 GB); every Table-I column is a mean over samples, so the
    sample-weighted mean of the chunks' columns is the whole split's."""
    model, model_cfg, bev_cfg, meta = load_model(path)
    data = SampleDataset(cache, split, model_cfg)
    keep = np.flatnonzero(~data.perturbed)
    parts, preds = [], []
    for start in range(0, len(keep), chunk):
        idx = keep[start:start + chunk]
        pred, costs = _predict(model, data, idx)
        occ = unpack_occupancy(data.future_occ[idx], bev_cfg.width_px)
        parts.append(open_loop_metrics(pred, data.targets["expert_waypoints"][idx], data.bev(idx), occ, bev_cfg,
                                       model_cfg.dt_s, costs, data.cost_targets(idx) if costs is not None else None))
        preds.append(pred)
    metrics = _sample_weighted(parts)
    # issue 14: how far plans first swing away from a turn (and the expert targets on the same frames)
    metrics.update(turn_bulge_metrics(np.concatenate(preds), data.targets["expert_waypoints"][keep], model_cfg.dt_s))
    return metrics, meta


def _predict(model: torch.nn.Module, data: SampleDataset, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Waypoints ``[n, T, 4]`` and cost maps (None for a model without) of samples ``idx``, BATCH at a time."""
    preds, costs = [], []
    with torch.inference_mode():
        for start in range(0, len(idx), BATCH):
            batch = idx[start:start + BATCH]
            out = model(torch.from_numpy(data.bev(batch)), torch.from_numpy(data.states[batch]))
            preds.append(out.waypoints.numpy())
            if out.cost_maps is not None:
                costs.append(out.cost_maps.numpy())
    return np.concatenate(preds), (np.concatenate(costs) if costs else None)


def _sample_weighted(parts: list[dict[str, float]]) -> dict[str, float]:
    """Per-chunk metrics (each with its ``samples``) combined: sample-weighted means, ``samples`` summed."""
    weights = np.array([p["samples"] for p in parts])
    out = {key: float(np.dot(weights, [p[key] for p in parts]) / weights.sum()) for key in parts[0]
           if key != "samples"}
    out["samples"] = float(weights.sum())
    return out


def constant_velocity_metrics(cache: Path, split: str, bev_cfg: BevConfig | None = None) -> dict[str, float]:
    """The same metrics for 'keep speed and heading', on the cache's BEV (``bev_cfg``: its geometry and channels,
    e.g. the shipped checkpoint's; None: the ``fast`` preset)."""
    raw = load_split(cache, split)
    keep = ~raw["perturbed"]
    t = 0.5 * np.arange(1, 13)
    v0 = np.maximum(raw["states"][keep, 0], 0.0)[:, None]
    plan = np.stack([v0 * t, 0 * v0 * t, 0 * v0 * t, v0 + 0 * t], axis=-1)
    cfg = bev_cfg or bev_preset("fast")
    return open_loop_metrics(plan, raw["future"][keep].astype(float), raw["bev"][keep],
                             unpack_occupancy(raw["future_occ"][keep], cfg.width_px), cfg)


# the commands that generate the expert sets of the README, by manifest (a card names how its data was made)
DATA_COMMANDS = {
    "data/expert/manifest.json": "vtt-data generate --out data/expert --maps 20 --minutes 8 --seed 7 --workers 2",
    "data/expert10h/manifest.json": "vtt-data generate --out data/expert10h --maps 75 --minutes 8 --seed 11 "
                                    "--workers 2",
}
# the shipped checkpoint's (the speed-limit inputs on the 10 h set; before them: params/train_default.yaml)
DEFAULT_TRAIN_COMMAND = "vtt-train --config params/train_speed_limits_10h.yaml --ship-into-package"


def _bev_line(bev: dict[str, Any], inputs: dict[str, Any] | None) -> str:
    cfg = BevConfig.from_dict(bev)
    channels = (inputs or {}).get("channels") or cfg.channel_names
    limits = " with the speed-limit channel" if "speed_limits" in channels else ""
    states = ", ".join((inputs or {}).get("states") or ["the 7 legacy states"])
    return (f"{cfg.height_px} x {cfg.width_px} px at {cfg.resolution_m} m/px, {len(channels)} channels{limits}; "
            f"dynamic states: {states}")


def _augmentation_line(settings: dict[str, Any]) -> str:
    """What the train split adds to the expert's samples, from the cache's settings."""
    pose = f"{100 * settings.get('augment_probability', 0.3):.0f} % pose-perturbed copies"
    slow = settings.get("slow_probability", 0.0)
    return pose + (f" and {100 * slow:.0f} % slowed copies (the ego slower than the expert)" if slow else "")


def card(rows: dict[str, dict[str, float]], metas: dict[str, dict[str, Any]], index: dict[str, Any],
         shipped: str, split: str, train_command: str = DEFAULT_TRAIN_COMMAND, notes: str = "") -> str:
    """The card's own part (title to the open-loop table and ``notes``); the other sections are added by
    their own options and kept by :func:`keep_sections`."""
    header = ["model"] + [c[1] for c in OPEN_LOOP_COLUMNS] + ["samples"]
    table = [[name] + [m.get(c[0]) for c in OPEN_LOOP_COLUMNS] + [int(m["samples"])] for name, m in rows.items()]
    counts: dict[str, dict[str, int]] = {}
    for entry in index["logs"]:
        c = counts.setdefault(entry["split"], {"logs": 0, "samples": 0, "maps": set()})
        c["logs"] += 1
        c["samples"] += entry["samples"]
        c["maps"].add(entry["map_id"])
    data_lines = [f"- {s}: {c['logs']} logs on {len(c['maps'])} maps, {c['samples']} samples"
                  for s, c in sorted(counts.items())]
    ship = metas[shipped]
    manifest = ship["train_config"]["data"]["manifest"]
    command = DATA_COMMANDS.get(manifest)
    source = f"`{command}`" if command else f"the logs of `{manifest}`"
    cv = rows["constant_velocity"]["fde_6s_m"]
    gain = 100 * (1 - rows[shipped]["fde_6s_m"] / cv)
    bulge = {k: rows[shipped].get(f"{k}_turn_bulge_p95_m") for k in ("right", "left", "expert_right", "expert_left")}
    batch = ship["train_config"]["optim"]["batch_size"]
    train_samples = counts.get("train", {}).get("samples", 0)
    # epochs as trained (a run stopped by max_steps ends inside an epoch: the checkpoint's epoch counts whole ones)
    epochs = f"{ship['step'] * batch / train_samples:.1f} epochs" if train_samples else f"{ship['epoch']} epochs"
    init = ship["train_config"].get("init_checkpoint")
    start = f", fine-tuned from `{init}`" if init else ""
    lines = [
        "# Model card: vtt_ros/resources/vtt_default.pt", "",
        f"VTT ({ship['model_config']['kind']}, preset `{ship['train_config']['model_preset']}`, "
        f"{ship.get('parameters', 0):,} parameters). BEV: {_bev_line(ship['bev_config'], ship.get('inputs'))}.", "",
        "## Data", "",
        f"SUMO expert logs from {source}, split by map (test maps are never trained on); samples every 0.5 s, "
        f"{_augmentation_line(index.get('settings', {}))} in train (data hash `{index['data_hash']}`):", "",
        *data_lines, "",
        "## Training", "",
        f"`{train_command}`{start}: {ship['step']} steps of batch {batch} ({epochs} of the train split), "
        f"{ship.get('train_seconds', 0) / 60:.0f} min "
        f"on this 2-core CPU machine, {ship['train_config'].get('num_threads', 1)} torch thread(s) (shared with "
        f"other jobs); seed {ship['train_config']['seed']}. Validation after each epoch and at the last step:", "",
        "```json", json.dumps([{k: round(v, 3) if isinstance(v, float) else v for k, v in h.items()
                                if k in ("epoch", "step", "ade_6s_m", "fde_6s_m", "val_loss")}
                               for h in ship.get("history", [])], indent=1), "```", "",
        f"## Open-loop metrics on the held-out `{split}` maps (unperturbed samples)", "",
        markdown_table(header, table, {c[1]: c[2] for c in OPEN_LOOP_COLUMNS}),
        f"FDE@6s of the shipped VTT is {gain:.0f} % lower than the constant-velocity baseline "
        f"(target: at least 30 %).",
        "Turn bulge (issue 14): the largest lateral excursion opposite to a left / right turn in the first 2 s of "
        "a plan, on the frames whose expert future turns (p95, m): shipped model right "
        f"{_fmt(bulge['right'])} / left {_fmt(bulge['left'])}, its expert targets right "
        f"{_fmt(bulge['expert_right'])} / left {_fmt(bulge['expert_left'])} (target <= 0.3).", "",
        "Crash and off-road rates come from the footprint against the other objects' future occupancy and the "
        "drivable raster; the expert itself scores about 0 % crash and a few % off-road (feasible U-turns leave "
        "two-lane roads; see README), which bounds what these columns can show.", "",
        notes.strip(), "",
        f"Machine: {platform.platform()}, torch {torch.__version__}.", "",
    ]
    return "\n".join(lines)


def _fmt(value: float | None) -> str:
    return "-" if value is None or not np.isfinite(value) else f"{value:.2f}"


# sections written by their own options: regenerating the card's own part keeps them (and their JSON rows)
KEPT_SECTION_HEADINGS = ("## Closed loop: DAgger", "## Closed loop: the planner backends",
                         "## Equal-budget Table I", "## Closed loop per model")
KEPT_JSON_KEYS = ("dagger_closed_loop", "closed_loop", "closed_loop_dense", "closed_loop_unseen", "equal_budget",
                  "equal_budget_run", "equal_budget_longer_runs", "closed_loop_models")


def keep_sections(new_text: str, old_text: str) -> str:
    """``new_text`` followed by every section of ``old_text`` whose heading starts with one of
    :data:`KEPT_SECTION_HEADINGS` (in their old order)."""
    kept = []
    for part in ("\n" + old_text).split("\n## ")[1:]:
        section = "## " + part
        if section.startswith(KEPT_SECTION_HEADINGS):
            kept.append(section.rstrip("\n") + "\n")
    return "\n".join([new_text.rstrip("\n") + "\n", *kept])


DAGGER_HEADING = "## Closed loop: DAgger round vs perturbation-only (held-out maps, world-sim)"


def dagger_section(table: dict[str, Any], notes: str = "") -> str:
    """The closed-loop before / after table of ``vtt_ros.dagger.evaluate table`` (its ``table.json``) as a card
    section; ``notes`` (Markdown) says what was run and what the numbers mean."""
    return "\n".join([DAGGER_HEADING, "", dagger_markdown(table), notes.strip(), ""])


def with_dagger_section(card_text: str, section: str) -> str:
    """``card_text`` with its DAgger section replaced by ``section`` (appended when it has none)."""
    start = card_text.find(DAGGER_HEADING)
    if start < 0:
        return card_text.rstrip("\n") + "\n\n" + section
    end = card_text.find("\n## ", start + len(DAGGER_HEADING))
    return card_text[:start] + section + ("" if end < 0 else "\n" + card_text[end + 1:])


CLOSED_LOOP_HEADING = "## Closed loop: the planner backends"


def closed_loop_rows(metrics: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per planner of a ``vtt-replay`` metrics.json: {planner, ds_pct, rc_pct, progress_pct,
    collision_rate_pct (routes with any collision), safe_stop_frames_pct, free_road_speed_pct, per_scenario
    {type: ds_pct}}."""
    rows = []
    for planner, result in metrics.items():
        if not isinstance(result, dict) or "overall" not in result:
            continue  # not a planner: e.g. vtt-replay's top-level failed_episodes list
        overall, episodes = result["overall"], result.get("episodes", [])
        collided = sum(1 for e in episodes if sum(e["collisions"].values()) > 0)
        rows.append({"planner": planner, "ds_pct": overall["driving_score_pct"],
                     "rc_pct": overall["route_completion_pct"], "progress_pct": overall.get("progress_pct"),
                     "collision_rate_pct": 100.0 * collided / len(episodes) if episodes else None,
                     "safe_stop_frames_pct": overall.get("safe_stop_frames_pct"),
                     "free_road_speed_pct": overall.get("free_road_speed_pct"),
                     "per_scenario": {s: v["driving_score_pct"] for s, v in result.get("per_scenario", {}).items()}})
    return rows


# the closed-loop sets besides the test maps: (card JSON key, title of its table)
CLOSED_LOOP_EXTRA_SETS = (("closed_loop_dense", "Dense traffic:"),
                          ("closed_loop_unseen", "Unseen maps (no model trained on them):"))


def closed_loop_section(rows: list[dict[str, Any]], notes: str = "",
                        dense_rows: list[dict[str, Any]] | None = None,
                        unseen_rows: list[dict[str, Any]] | None = None) -> str:
    """The closed-loop table (``closed_loop_rows``) as a card section, per-scenario DS included; with
    ``dense_rows`` / ``unseen_rows`` a table for the dense-traffic / unseen-map set under it."""
    parts = [CLOSED_LOOP_HEADING, "", "Test maps:", "", _closed_loop_table(rows)]
    for (_key, title), extra in zip(CLOSED_LOOP_EXTRA_SETS, (dense_rows, unseen_rows), strict=True):
        if extra:
            parts += ["", title, "", _closed_loop_table(extra)]
    return "\n".join([*parts, "", notes.strip(), ""])


def _closed_loop_table(rows: list[dict[str, Any]]) -> str:
    scenarios = sorted({s for r in rows for s in r["per_scenario"]})
    header = ["planner", "DS %", "RC %", "progress %", "collision routes %", "safe-stop frames %",
              "free-road speed % of limit", *scenarios]
    table = [[r["planner"], r["ds_pct"], r["rc_pct"], r["progress_pct"], r["collision_rate_pct"],
              r["safe_stop_frames_pct"], r.get("free_road_speed_pct"), *(r["per_scenario"].get(s) for s in scenarios)]
             for r in rows]
    return markdown_table(header, table, {h: "{:.1f}" for h in header})


def with_section(card_text: str, heading: str, section: str) -> str:
    """``card_text`` with the section under ``heading`` replaced by ``section`` (appended when it has none)."""
    start = card_text.find(heading)
    if start < 0:
        return card_text.rstrip("\n") + "\n\n" + section
    end = card_text.find("\n## ", start + len(heading))
    return card_text[:start] + section + ("" if end < 0 else "\n" + card_text[end + 1:])


CLOSED_LOOP_MODELS_HEADING = "## Closed loop per model (the paper's Fig. 7)"


def closed_loop_model_rows(runs: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """``runs``: model name -> the metrics.json of a ``vtt-replay --checkpoint`` run of that model (one learned
    planner in it). Rows {model, planner, scenario, episodes, ds_pct, rc_pct, collision_rate_pct (routes with
    any collision), free_road_speed_pct}, one per model and scenario type, plus scenario ``all``."""
    rows = []
    for model, metrics in runs.items():
        planners = [p for p, r in metrics.items() if isinstance(r, dict) and "overall" in r]
        if len(planners) != 1:
            raise ValueError(f"the closed-loop run of {model} holds the planners {planners}: give one run of one "
                             "learned planner per model (vtt-replay --checkpoint C --planners vtt)")
        result = metrics[planners[0]]
        groups = {"all": (result["overall"], result.get("episodes", []))}
        for scenario, values in result.get("per_scenario", {}).items():
            groups[scenario] = (values, [e for e in result.get("episodes", [])
                                         if scenario in e.get("scenario_types", [])])
        for scenario, (values, episodes) in groups.items():
            collided = sum(1 for e in episodes if sum(e["collisions"].values()) > 0)
            rows.append({"model": model, "planner": planners[0], "scenario": scenario,
                         "episodes": len(episodes), "ds_pct": values["driving_score_pct"],
                         "rc_pct": values["route_completion_pct"],
                         "collision_rate_pct": 100.0 * collided / len(episodes) if episodes else None,
                         "free_road_speed_pct": values.get("free_road_speed_pct")})
    return rows


def closed_loop_models_section(rows: list[dict[str, Any]], notes: str = "") -> str:
    """DS / RC / collision routes per model (rows) and scenario type (column groups), like Fig. 7."""
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    models = list(dict.fromkeys(r["model"] for r in rows))
    cell = {(r["model"], r["scenario"]): r for r in rows}
    tables = []
    for key, title in (("ds_pct", "DS %"), ("rc_pct", "RC %"), ("collision_rate_pct", "collision routes %")):
        header = [f"model: {title}", *(f"{s} ({cell.get((models[0], s), {}).get('episodes', '-')})"
                                       for s in scenarios)]
        table = [[m, *(cell.get((m, s), {}).get(key) for s in scenarios)] for m in models]
        tables += [markdown_table(header, table, {h: "{:.1f}" for h in header}), ""]
    speeds = ", ".join(f"{m} {cell[(m, 'all')]['free_road_speed_pct']:.0f} %" for m in models
                       if cell.get((m, "all"), {}).get("free_road_speed_pct") is not None)
    lines = [CLOSED_LOOP_MODELS_HEADING, "",
             "Each model's checkpoint driven by the same stack (learned-trajectory backend, world-sim on the "
             "held-out test maps); columns: scenario type (routes). A route counts in every type it has.", "",
             *tables]
    if speeds:
        lines += [f"Free-road speed, % of the limit (target >= 90 %): {speeds}.", ""]
    return "\n".join([*lines, notes.strip(), ""])


def write_closed_loop_models(out: Path, runs: dict[str, dict[str, Any]], notes: str = "") -> None:
    """Replace (or append) the per-model closed-loop section of the card ``out`` and its JSON's
    ``closed_loop_models`` rows."""
    rows = closed_loop_model_rows(runs)
    out.write_text(with_section(out.read_text(), CLOSED_LOOP_MODELS_HEADING, closed_loop_models_section(rows, notes)))
    card_json = out.with_suffix(".json")
    payload = json.loads(card_json.read_text()) if card_json.is_file() else {}
    payload["closed_loop_models"] = rows
    card_json.write_text(json.dumps(payload, indent=2))


def parse_model_runs(items: list[str]) -> dict[str, dict[str, Any]]:
    """``MODEL=METRICS_JSON`` strings -> model -> the parsed metrics; ValueError naming a bad item."""
    runs = {}
    for item in items:
        model, sep, path = item.partition("=")
        if not sep or not model or not Path(path).is_file():
            raise ValueError(f"--closed-loop-models expects MODEL=METRICS_JSON with an existing file, got '{item}'")
        runs[model] = json.loads(Path(path).read_text())
    return runs


EQUAL_BUDGET_HEADING = "## Equal-budget Table I"
# the open-loop columns of an equal-budget row (vtt_ros.train_equal_budget), in the order
EQUAL_BUDGET_METRICS = ("ade_3s_m", "fde_3s_m", "ade_6s_m", "fde_6s_m", "crash_rate_3s_pct", "crash_rate_6s_pct",
                        "offroad_rate_3s_pct", "offroad_rate_6s_pct", "svf_diff_pct")


def val_curve_lines(result: dict[str, Any]) -> list[str]:
    """One Markdown bullet per model: its validation FDE@6s by step, the mean over the seeds that reached it."""
    by_model: dict[str, dict[int, list[float]]] = {}
    for row in result["rows"]:
        curve = result.get("val_curves", {}).get(f"{row['model']}_s{row['seed']}", [])
        for point in curve:
            if point.get("fde_6s_m") is not None:
                by_model.setdefault(row["model"], {}).setdefault(int(point["step"]), []).append(point["fde_6s_m"])
    return [f"- {model}: " + ", ".join(f"{np.mean(v):.2f} @ {step}" for step, v in sorted(points.items()))
            for model, points in by_model.items()]


_EB_COLUMNS = [c for key in EQUAL_BUDGET_METRICS for c in OPEN_LOOP_COLUMNS if c[0] == key]  # (key, header, fmt)
SPREAD = "half the range over seeds (for two seeds: the distance from the mean to either)"


def mean_spread(values: list[float | None]) -> tuple[float, float] | None:
    """(mean, half the range) of the non-null ``values``; None when there are none."""
    present = [float(v) for v in values if v is not None]
    if not present:
        return None
    return float(np.mean(present)), 0.5 * (max(present) - min(present))


def equal_budget_summary(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per model (in the rows' order): seeds, steps, epochs / minutes (mean, spread) and each metric's
    (mean, spread) over its seeds (None for a metric no seed has, e.g. bc's svf_diff_pct)."""
    by_model: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        by_model.setdefault(row["model"], []).append(row)
    return {model: {"seeds": [r["seed"] for r in runs], "steps": sorted({int(r["steps"]) for r in runs}),
                    **{k: mean_spread([r.get(k) for r in runs]) for k in ("epochs", "minutes", *EQUAL_BUDGET_METRICS)}}
            for model, runs in by_model.items()}


def _pm(value: tuple[float, float] | None, fmt: str = "{:.2f}") -> str | None:
    return None if value is None else f"{fmt.format(value[0])} ± {fmt.format(value[1])}"


def equal_budget_verdict(summary: dict[str, dict[str, Any]], reference: str = "vtt") -> str:
    """Which model is best on FDE@6s (lowest mean), and where ``reference`` is not, by how much and whether the
    gap is larger than the seed spread (the sum of both half-ranges)."""
    scored = {m: s["fde_6s_m"] for m, s in summary.items() if s["fde_6s_m"] is not None}
    if not scored:
        return "No run has an FDE@6s."
    best = min(scored, key=lambda m: scored[m][0])
    text = f"Best on FDE@6s: **{best}** ({_pm(scored[best])} m)."
    others = [m for m in scored if m != best]
    if reference not in scored or not others:
        return text
    if best == reference:
        runner = min(others, key=lambda m: scored[m][0])
        gap, spread = scored[runner][0] - scored[best][0], scored[runner][1] + scored[best][1]
        return text + (f" VTT leads the next best ({runner}, {_pm(scored[runner])} m) by {gap:.2f} m, "
                       + _against_spread(gap, spread, summary, (best, runner), "more than", "no more than")
                       + ".")
    gap, spread = scored[reference][0] - scored[best][0], scored[reference][1] + scored[best][1]
    return text + (f" **VTT is not the best at this budget**: its FDE@6s is {_pm(scored[reference])} m, "
                   f"{gap:.2f} m ({100 * gap / scored[best][0]:.0f} %) above {best}'s; the gap is "
                   + _against_spread(gap, spread, summary, (best, reference), "larger than", "within") + ".")


def _against_spread(gap: float, spread: float, summary: dict[str, dict[str, Any]], models: tuple[str, str],
                    larger: str, within: str) -> str:
    """'<larger|within> the seed spread (x m)', or that there is none to compare with (a model of one seed)."""
    if min(len(summary[m]["seeds"]) for m in models) < 2:
        return "with one seed of " + " / ".join(m for m in models if len(summary[m]["seeds"]) < 2) + \
            " no seed spread to compare with"
    return f"{larger if gap > spread else within} the seed spread ({spread:.2f} m)"


def equal_budget_section(result: dict[str, Any], notes: str = "", longer: list[dict[str, Any]] = ()) -> str:
    """The card section of an ``equal_budget.json`` (vtt_ros.train_equal_budget): per model mean ± spread;
    ``longer``: further tables of the same kind at other budgets (e.g. the leading models only, longer), each a
    subsection after the first table and before ``notes``."""
    lines = [EQUAL_BUDGET_HEADING, "", *_equal_budget_table(result)]
    for other in longer:
        steps = sorted({int(r["steps"]) for r in other["rows"]})
        models = list(dict.fromkeys(r["model"] for r in other["rows"]))  # the table's row order
        seeds = sorted({int(r["seed"]) for r in other["rows"]})  # two subsections may share a budget
        lines += ["", f"### {' / '.join(map(str, steps))} steps, seeds {', '.join(map(str, seeds))}: "
                  f"{', '.join(models)}{_other_data(other, result)}{_other_evaluation(other, result)}", "",
                  *_equal_budget_table(other)]
    lines += ["", notes.strip(), ""]
    return "\n".join(lines)


def _other_data(other: dict[str, Any], first: dict[str, Any]) -> str:
    """' (other data: hash `H`)' when a further table was trained on other data than the first one (its numbers
    are not comparable with the first table's), else ''."""
    other_hash = other.get("data_hash")
    return "" if other_hash in (None, first.get("data_hash")) else f" (other data: hash `{other_hash}`)"


def _other_evaluation(other: dict[str, Any], first: dict[str, Any]) -> str:
    """' (evaluated on ...)' when a further table was evaluated on other samples than the first one (another set
    with train_equal_budget --eval-data, or another split), else ''."""
    def where(result: dict[str, Any]) -> tuple[str | None, str]:
        return (result.get("eval_data") or {}).get("data_hash"), result.get("split", "test")

    if where(other) == where(first):
        return ""
    eval_data = other.get("eval_data")
    if eval_data:
        return f" (evaluated on another set: {eval_data['maps']} unseen maps, data hash `{eval_data['data_hash']}`)"
    return f" (evaluated on its own set's `{other.get('split', 'test')}` maps)"


def _eval_data_words(eval_data: dict[str, Any] | None) -> str:
    """' of another set (...)' for a table evaluated with train_equal_budget --eval-data, else ''."""
    if not eval_data:
        return ""
    return (f" of another set, none of whose maps was trained on (`{eval_data['manifest']}`, data hash "
            f"`{eval_data['data_hash']}`: {eval_data['maps']} maps, {eval_data['logs']} logs)")


def _equal_budget_table(result: dict[str, Any]) -> list[str]:
    """One equal-budget run's description, table, verdict, validation curves, failures and command."""
    summary = equal_budget_summary(result["rows"])
    header = ["model", "seeds", "steps", "batch", "epochs", "minutes / run", *(c[1] for c in _EB_COLUMNS)]
    table = [[model, ", ".join(str(s) for s in info["seeds"]), ", ".join(str(s) for s in info["steps"]),
              str(result.get("batch_size", "-")), _pm(info["epochs"]), _pm(info["minutes"], "{:.1f}"),
              *(_pm(info[c[0]]) for c in _EB_COLUMNS)] for model, info in summary.items()]
    steps = sorted({s for info in summary.values() for s in info["steps"]})
    lines = [f"Every model trained on the same cache (data hash `{result.get('data_hash', '?')}`) for the same "
             f"number of optimiser steps with batch {result.get('batch_size', '?')}, seeds "
             f"{', '.join(str(s) for s in result.get('seeds', []))}; `{result.get('checkpoint', 'last.pt')}` "
             f"(after exactly those steps) evaluated on the held-out `{result.get('split', 'test')}` maps"
             f"{_eval_data_words(result.get('eval_data'))} (unperturbed samples). Cells: mean ± {SPREAD}. "
             "Minutes: training wall time of one run "
             f"({result.get('parallel', 1)} runs side by side, one torch thread each).", "",
             markdown_table(header, table, {}),
             equal_budget_verdict(summary)]
    if len(steps) > 1:
        lines.append(f"**Not an equal budget:** the runs differ in steps ({', '.join(map(str, steps))}).")
    curves = val_curve_lines(result)
    if curves:
        lines += ["", "Validation FDE@6s (m, mean over seeds) at the epoch ends and the last step, to tell a model "
                  "still improving at this budget from a converged one:", "", *curves]
    if result.get("failed"):
        lines.append("Failed runs (not in the table): " + ", ".join(
            f"{f['model']} seed {f['seed']} ({f.get('stage', '?')})" for f in result["failed"]) + ".")
    lines += ["", f"Command: `{result.get('command', '?')}`."]
    return lines


def write_equal_budget(out: Path, result: dict[str, Any], notes: str = "",
                       longer: list[dict[str, Any]] = ()) -> None:
    """Replace (or append) the equal-budget section of the card ``out`` and its JSON's ``equal_budget`` rows
    (each row says its ``steps``; ``equal_budget_run``: the settings and failures of the first run,
    ``equal_budget_longer_runs``: those of the ``longer`` ones); no checkpoint is evaluated."""
    out.write_text(with_section(out.read_text(), EQUAL_BUDGET_HEADING, equal_budget_section(result, notes, longer)))
    card_json = out.with_suffix(".json")
    payload = json.loads(card_json.read_text()) if card_json.is_file() else {}
    payload["equal_budget"] = unique_runs(row for run in (result, *longer) for row in rows_with_data_hash(run))
    payload["equal_budget_run"] = _run_settings(result)
    payload["equal_budget_longer_runs"] = [_run_settings(run) for run in longer]
    card_json.write_text(json.dumps(payload, indent=2))


def rows_with_data_hash(result: dict[str, Any]) -> list[dict[str, Any]]:
    """The rows of one equal-budget table, each with the ``data_hash`` of the data it was trained on (so that
    rows of the same model, seed and steps on other data can be told apart in ``equal_budget``)."""
    data = result.get("data_hash")
    rows = [row if data is None or "data_hash" in row else {**row, "data_hash": data} for row in result["rows"]]
    if result.get("eval_data"):  # the same runs evaluated on another set: rows that say so
        rows = [{**row, "eval_data_hash": result["eval_data"]["data_hash"]} for row in rows]
    return rows


def unique_runs(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows without repeats, in order: a later table that adds seeds repeats the rows of the runs it shares
    with an earlier one (the same checkpoints, evaluated once). Only equal rows are dropped: runs that merely
    share (model, seed, steps), e.g. on another cache, stay."""
    kept: list[dict[str, Any]] = []
    for row in rows:
        if row not in kept:
            kept.append(row)
    return kept


def _run_settings(result: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in result.items() if k != "rows"}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoints", nargs="+", type=Path, help="the first is the shipped one")
    parser.add_argument("--cache", type=Path, default=Path("data/cache10h_fast_limits"),
                        help="sample cache scored (the shipped checkpoint's: it holds the speed-limit inputs; each "
                             "checkpoint picks its own channels and states from it by name)")
    parser.add_argument("--labels", nargs="+", help="row names of --checkpoints, in order (default: the model kind)")
    parser.add_argument("--split", default="test")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--dagger-table", type=Path, help="table.json of `python -m vtt_ros.dagger.evaluate table`")
    parser.add_argument("--dagger-notes", type=Path, help="Markdown under the DAgger table")
    parser.add_argument("--closed-loop", type=Path, help="metrics.json of a `vtt-replay` run of the planner backends: "
                        "(re)writes the card's closed_loop rows and section only")
    parser.add_argument("--closed-loop-notes", type=Path, help="Markdown under the closed-loop table")
    parser.add_argument("--closed-loop-dense", type=Path, help="metrics.json of the same planners on the "
                        "dense-traffic set: a second table and the card's closed_loop_dense rows (without it, "
                        "both are removed: they would be of another run)")
    parser.add_argument("--closed-loop-unseen", type=Path, help="metrics.json of the same planners on maps no "
                        "model trained on: a third table and the card's closed_loop_unseen rows (removed "
                        "without it, as the dense ones)")
    parser.add_argument("--equal-budget", type=Path, nargs="+", metavar="EQUAL_BUDGET_JSON",
                        help="equal_budget.json of `python -m vtt_ros.train_equal_budget`: (re)writes the card's "
                             "equal_budget rows and section only; further files (other budgets, e.g. the leading "
                             "models trained longer) become subsections after the first table")
    parser.add_argument("--equal-budget-notes", type=Path, help="Markdown under the equal-budget table")
    parser.add_argument("--closed-loop-models", nargs="+", metavar="MODEL=METRICS_JSON",
                        help="per model, the metrics.json of `vtt-replay --checkpoint C --planners vtt --mode "
                             "world-sim`: (re)writes the card's closed_loop_models rows and section only")
    parser.add_argument("--closed-loop-models-notes", type=Path, help="Markdown under the per-model tables")
    parser.add_argument("--train-command", default=DEFAULT_TRAIN_COMMAND,
                        help="how the shipped checkpoint was trained (the card's Training section)")
    parser.add_argument("--notes", type=Path, help="Markdown under the open-loop table (what the numbers mean, "
                        "where VTT does not lead, how the run was made)")
    args = parser.parse_args(argv)
    if args.closed_loop_models:
        try:
            runs = parse_model_runs(args.closed_loop_models)
            write_closed_loop_models(args.out, runs, args.closed_loop_models_notes.read_text()
                                     if args.closed_loop_models_notes else "")
        except ValueError as err:
            parser.error(str(err))
        print(f"wrote the per-model closed-loop section of {args.out}")
        return 0
    if args.equal_budget is not None:
        if args.checkpoints:
            parser.error("--equal-budget only (re)writes its section of an existing card: run it without "
                         "--checkpoints, after the card is written")
        first, *longer = (json.loads(path.read_text()) for path in args.equal_budget)
        write_equal_budget(args.out, first, args.equal_budget_notes.read_text() if args.equal_budget_notes else "",
                           longer)
        print(f"wrote the equal-budget section of {args.out}")
        if args.closed_loop is None and args.dagger_table is None:
            return 0
    if args.closed_loop is not None:
        rows = closed_loop_rows(json.loads(args.closed_loop.read_text()))
        extra = [closed_loop_rows(json.loads(path.read_text())) if path else None
                 for path in (args.closed_loop_dense, args.closed_loop_unseen)]
        notes = args.closed_loop_notes.read_text() if args.closed_loop_notes else ""
        args.out.write_text(with_section(args.out.read_text(), CLOSED_LOOP_HEADING,
                                         closed_loop_section(rows, notes, *extra)))
        card_json = args.out.with_suffix(".json")
        payload = json.loads(card_json.read_text()) if card_json.is_file() else {}
        payload["closed_loop"] = rows
        for (key, _title), set_rows in zip(CLOSED_LOOP_EXTRA_SETS, extra, strict=True):
            if set_rows is not None:
                payload[key] = set_rows
            else:  # a table of earlier routes would sit beside these rows as if it were of the same run
                payload.pop(key, None)
        card_json.write_text(json.dumps(payload, indent=2))
        print(f"wrote the closed-loop section of {args.out}")
        return 0
    if args.dagger_table is not None and not args.checkpoints:  # only (re)write the DAgger section
        table = json.loads(args.dagger_table.read_text())
        notes = args.dagger_notes.read_text() if args.dagger_notes else ""
        args.out.write_text(with_dagger_section(args.out.read_text(), dagger_section(table, notes)))
        card_json = args.out.with_suffix(".json")
        rows = json.loads(card_json.read_text()) if card_json.is_file() else {}
        rows["dagger_closed_loop"] = table
        card_json.write_text(json.dumps(rows, indent=2))
        print(f"wrote the DAgger section of {args.out}")
        return 0
    if not args.checkpoints:
        parser.error("--checkpoints is required (or --dagger-table alone to update the DAgger section)")
    rows, metas = {}, {}
    for path, label in zip(args.checkpoints, args.labels or [None] * len(args.checkpoints), strict=False):
        metrics, meta = evaluate_checkpoint(path, args.cache, args.split)
        name = label or meta["model_config"]["kind"]
        if name in rows:
            parser.error(f"two checkpoints are both '{name}': name them with --labels")
        rows[name], metas[name] = metrics, meta
        print(name, {k: round(v, 3) for k, v in metrics.items()})
    # on the BEV of the first checkpoint's cache (the shipped one's), not a fixed preset
    rows["constant_velocity"] = constant_velocity_metrics(args.cache, args.split, load_model(args.checkpoints[0])[2])
    shipped = next(iter(metas))  # the first checkpoint is the shipped one
    text = card(rows, metas, read_index(args.cache), shipped, args.split, args.train_command,
                args.notes.read_text() if args.notes else "")
    card_json = args.out.with_suffix(".json")
    old_payload = json.loads(card_json.read_text()) if card_json.is_file() else {}
    if args.out.is_file():
        text = keep_sections(text, args.out.read_text())
    payload: dict[str, Any] = {**dict(rows), **{k: old_payload[k] for k in KEPT_JSON_KEYS if k in old_payload}}
    if args.dagger_table is not None:
        table = json.loads(args.dagger_table.read_text())
        notes = args.dagger_notes.read_text() if args.dagger_notes else ""
        text = with_dagger_section(text, dagger_section(table, notes))
        payload["dagger_closed_loop"] = table
    args.out.write_text(text)
    (args.out.with_suffix(".json")).write_text(json.dumps(payload, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
