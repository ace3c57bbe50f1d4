"""Equal-budget Table I tooling: tiny runs of two model kinds end to end, resume, a failed run, the card section."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
import yaml
from sample_bags import split_sample_bags

from vtt_ros.model_card import (
    EQUAL_BUDGET_HEADING,
    equal_budget_section,
    equal_budget_summary,
    evaluate_checkpoint,
    rows_with_data_hash,
    unique_runs,
)
from vtt_ros.model_card import main as card_main
from vtt_ros.train.checkpoint import read_checkpoint
from vtt_ros.train_equal_budget import RESULT_FILE, run_state
from vtt_ros.train_equal_budget import main as eb_main

SPLITS = {"car_following": "train", "lane_change": "test", "signalised_left_turn": "val"}
ROW_KEYS = {"model", "seed", "steps", "epochs", "minutes", "ade_3s_m", "fde_3s_m", "ade_6s_m", "fde_6s_m",
            "crash_rate_3s_pct", "crash_rate_6s_pct", "offroad_rate_3s_pct", "offroad_rate_6s_pct", "svf_diff_pct"}
STEPS = 3


def _tiny_config(root: Path, kind: str) -> dict:
    return {"model_preset": "tiny", "model_kind": kind,
            "data": {"manifest": str(root / "bags" / "manifest.json"), "cache_dir": str(root / "cache"),
                     "bev_preset": "fast", "augment_probability": 0.0},
            "optim": {"batch_size": 16, "epochs": 6, "time_budget_s": 6000, "warmup_steps": 2},
            "out_dir": str(root / "unused"), "num_threads": 2, "log_every": 1, "checkpoint_every": 500,
            "val_batches": 1}


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    """vtt and bc, seeds 0 and 1, 3 steps each on the sample bags (one log per split); bc seed 1 fails: its
    out_dir holds a corrupt last.pt (vtt-train refuses to resume from it)."""
    root = tmp_path_factory.mktemp("eb")
    split_sample_bags(root, SPLITS)
    configs = root / "params"
    configs.mkdir()
    (configs / "train_default.yaml").write_text(yaml.safe_dump(_tiny_config(root, "vtt")))
    (configs / "train_bc.yaml").write_text(yaml.safe_dump(_tiny_config(root, "bc")))
    out = root / "out"
    (out / "bc_s1").mkdir(parents=True)
    (out / "bc_s1" / "last.pt").write_bytes(b"not a checkpoint")
    argv = ["--steps", str(STEPS), "--models", "vtt", "bc", "--seeds", "0", "1", "--batch-size", "4",
            "--parallel", "2", "--out", str(out), "--config-dir", str(configs), "--split", "test"]
    code = eb_main(argv)
    return {"root": root, "out": out, "argv": argv, "code": code,
            "result": json.loads((out / RESULT_FILE).read_text())}


def test_every_finished_run_is_a_row_of_the_schema_at_equal_steps(table):
    rows = table["result"]["rows"]
    assert sorted((r["model"], r["seed"]) for r in rows) == [("bc", 0), ("vtt", 0), ("vtt", 1)]
    assert max(r["minutes"] for r in rows) > 0  # the checkpoint's own training time
    for row in rows:
        assert set(row) == ROW_KEYS
        assert row["steps"] == STEPS and row["minutes"] >= 0  # 3 tiny steps may round to 0.000 min
        assert row["epochs"] == pytest.approx(STEPS / table["result"]["steps_per_epoch"], abs=0.01)
        assert row["fde_6s_m"] > 0 and row["ade_3s_m"] <= row["ade_6s_m"] + 1e-9
    by = {(r["model"], r["seed"]): r for r in rows}
    assert by[("bc", 0)]["svf_diff_pct"] is None and by[("vtt", 0)]["svf_diff_pct"] is not None  # bc: no cost maps
    assert by[("vtt", 0)]["fde_6s_m"] != by[("vtt", 1)]["fde_6s_m"]  # the seeds are different runs
    curve = table["result"]["val_curves"]["vtt_s0"]  # validated once: the run stopped inside its first epoch
    assert [p["step"] for p in curve] == [STEPS] and curve[0]["fde_6s_m"] > 0


def test_each_run_trained_with_the_same_budget_and_its_own_seed(table):
    out = table["out"]
    weights = {}
    for name in ("vtt_s0", "vtt_s1", "bc_s0"):
        payload = read_checkpoint(out / name / "last.pt")
        optim = payload["train_config"]["optim"]
        assert payload["step"] == optim["max_steps"] == STEPS and optim["batch_size"] == 4
        assert optim["time_budget_s"] is None and optim["epochs"] > STEPS / table["result"]["steps_per_epoch"]
        assert payload["train_config"]["num_threads"] == 1 and payload["train_config"]["seed"] == int(name[-1])
        assert payload["data_hash"] == table["result"]["data_hash"]
        weights[name] = next(iter(payload["state_dict"].values()))
    assert not torch.equal(weights["vtt_s0"], weights["vtt_s1"])


def test_a_failed_run_is_reported_while_the_others_finish(table):
    assert table["code"] == 1
    (failed,) = table["result"]["failed"]
    assert (failed["model"], failed["seed"], failed["stage"]) == ("bc", 1, "train")
    assert failed["returncode"] != 0 and "vtt-train: error" in failed["error"]
    assert len(table["result"]["rows"]) == 3


def test_a_second_invocation_trains_nothing_again(table):
    out = table["out"]
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("*_s0/last.pt")}
    evals = {p: p.stat().st_mtime_ns for p in out.glob("*_s0/eval_test_last.json")}
    assert len(stamps) == len(evals) == 2
    seed0 = [*table["argv"][:table["argv"].index("--seeds")], "--seeds", "0",
             *table["argv"][table["argv"].index("--batch-size"):]]
    first_table = (out / RESULT_FILE).read_text()
    assert eb_main([*seed0, "--result", "seed0.json"]) == 0  # the finished runs of seed 0: nothing to train
    assert {p: p.stat().st_mtime_ns for p in out.glob("*_s0/last.pt")} == stamps
    assert {p: p.stat().st_mtime_ns for p in out.glob("*_s0/eval_test_last.json")} == evals  # not re-evaluated
    rows = json.loads((out / "seed0.json").read_text())["rows"]
    assert rows == [r for r in table["result"]["rows"] if r["seed"] == 0]
    assert (out / RESULT_FILE).read_text() == first_table  # --result: the first invocation's table is kept


def _other_set(root: Path, map_seed: int, as_net_file: bool = False) -> Path:
    """The sample bags again, every log in the test split, their map's net spec given ``map_seed`` (another seed:
    another road network, so its world.json gets another net hash); ``as_net_file``: recorded with --net on the
    training map's net file instead (no spec, the same net hash)."""
    bags = split_sample_bags(root, {name: "test" for name in SPLITS})
    manifest = json.loads((bags / "manifest.json").read_text())
    for entry in manifest["maps"].values():
        entry["net_spec"]["seed"] = map_seed
        if as_net_file:
            entry["net_spec"], entry["net_file"] = None, "bags/maps/sample_grid/net.net.xml"
        world = bags / entry["dir"] / "world.json"
        if map_seed != 7:
            world.write_text(json.dumps({**json.loads(world.read_text()), "net_sha256": f"other net {map_seed}"}))
    (bags / "manifest.json").write_text(json.dumps(manifest))
    return bags / "manifest.json"


def test_another_set_is_evaluated_on_its_own_cache_and_a_set_of_training_maps_is_refused(table, tmp_path, capsys):
    out, argv = table["out"], [*table["argv"][:table["argv"].index("--seeds")], "--seeds", "0",
                               *table["argv"][table["argv"].index("--batch-size"):]]
    for name, as_net_file in (("same_spec", False), ("same_net", True)):  # the training set's map, either way
        trained_map = _other_set(tmp_path / name, map_seed=7, as_net_file=as_net_file)
        assert eb_main([*argv, "--eval-data", str(trained_map), "--result", "refused.json"]) == 2
        assert "shares 1 maps with the training set" in capsys.readouterr().err
        assert not (out / "refused.json").exists()

    unseen = _other_set(tmp_path / "unseen", map_seed=8)
    cache = tmp_path / "unseen_cache"
    assert eb_main([*argv, "--eval-data", str(unseen), "--eval-cache", str(cache), "--result", "other.json"]) == 0
    result = json.loads((out / "other.json").read_text())
    eval_data = result["eval_data"]
    assert (eval_data["maps"], eval_data["logs"], eval_data["cache_dir"]) == (1, 3, str(cache))
    assert eval_data["data_hash"] != result["data_hash"]
    own = {(r["model"], r["seed"]): r for r in table["result"]["rows"]}
    for row in result["rows"]:  # the other set's three test logs, not the training set's one
        expected, _ = evaluate_checkpoint(out / f"{row['model']}_s0" / "last.pt", cache, "test")
        assert row["fde_6s_m"] == pytest.approx(expected["fde_6s_m"])
        assert row["fde_6s_m"] != own[(row["model"], 0)]["fde_6s_m"]
        assert (out / f"{row['model']}_s0" / f"eval_test_last_{eval_data['data_hash']}.json").is_file()
    assert json.loads((out / "vtt_s0" / "eval_test_last.json").read_text())["metrics"]["fde_6s_m"] == \
        own[("vtt", 0)]["fde_6s_m"]  # the own-set evaluation is kept apart
    card = tmp_path / "MODEL_CARD.md"
    card.write_text("# card\n")
    assert card_main(["--equal-budget", str(out / "other.json"), "--out", str(card)]) == 0
    assert f"of another set, none of whose maps was trained on (`{unseen}`" in card.read_text()
    rows = json.loads(card.with_suffix(".json").read_text())["equal_budget"]
    assert {r["eval_data_hash"] for r in rows} == {eval_data["data_hash"]}
    # the same runs on their own test maps as a further table: its heading says where it was evaluated
    assert card_main(["--equal-budget", str(out / "other.json"), str(out / RESULT_FILE), "--out", str(card)]) == 0
    assert "(evaluated on its own set's `test` maps)" in card.read_text()
    assert card_main(["--equal-budget", str(out / RESULT_FILE), str(out / "other.json"), "--out", str(card)]) == 0
    assert f"(evaluated on another set: 1 unseen maps, data hash `{eval_data['data_hash']}`)" in card.read_text()


def test_scoring_in_chunks_gives_the_metrics_of_one_pass(table):
    path, cache = table["out"] / "vtt_s0" / "last.pt", table["root"] / "cache"
    whole, _ = evaluate_checkpoint(path, cache, "test", chunk=10**9)
    chunked, _ = evaluate_checkpoint(path, cache, "test", chunk=6)  # several chunks, the last one shorter
    assert whole["samples"] > 3 * 6 and chunked["samples"] == whole["samples"]
    assert chunked == pytest.approx(whole, rel=1e-5, abs=1e-6, nan_ok=True)  # float32 sums: ~1e-7 apart
    assert whole["crash_rate_6s_pct"] >= whole["crash_rate_3s_pct"] and whole["svf_diff_pct"] > 0


def test_run_state_resumes_a_shorter_run_and_refuses_a_longer_or_other_batch(table, tmp_path):
    run = table["out"] / "vtt_s0"
    assert run_state(run, STEPS, 4)[0] == "done"
    assert run_state(run, STEPS + 5, 4) == ("resume", f"from step {STEPS}")
    assert run_state(run, STEPS - 1, 4)[0] == "failed"
    assert run_state(run, STEPS, 8)[0] == "failed"
    assert run_state(tmp_path, STEPS, 4)[0] == "fresh"


def test_the_card_gets_the_section_and_the_rows(table, tmp_path):
    card = tmp_path / "MODEL_CARD.md"
    card.write_text("# card\n\n## Other\n\ntext\n")
    card.with_suffix(".json").write_text(json.dumps({"vtt": {"fde_6s_m": 1.0}}))
    result = tmp_path / RESULT_FILE  # a copy of the first invocation's table
    result.write_text(json.dumps(table["result"]))
    for _ in range(2):  # replaced, not appended twice
        assert card_main(["--equal-budget", str(result), "--out", str(card)]) == 0
    text = card.read_text()
    assert text.count(EQUAL_BUDGET_HEADING) == 1 and "## Other" in text and "| vtt | 0, 1 | 3 | 4 |" in text
    payload = json.loads(card.with_suffix(".json").read_text())
    data = table["result"]["data_hash"]  # each row says the data it was trained on
    assert payload["equal_budget"] == [{**r, "data_hash": data} for r in table["result"]["rows"]]
    assert payload["vtt"] == {"fde_6s_m": 1.0}
    assert payload["equal_budget_run"]["failed"][0]["model"] == "bc"


def test_a_longer_budget_of_some_models_is_a_subsection_and_its_rows_say_their_steps(table, tmp_path):
    card = tmp_path / "MODEL_CARD.md"
    card.write_text("# card\n\n## Other\n\ntext\n")
    first, longer = tmp_path / "first.json", tmp_path / "longer.json"
    first.write_text(json.dumps(table["result"]))
    longer_rows = [_row("vtt", 0, 4.0), _row("vtt", 1, 4.2), _row("vtn", 0, 4.5), _row("vtn", 1, 4.6)]
    longer_rows = [{**r, "steps": 200} for r in longer_rows]
    longer.write_text(json.dumps({"rows": longer_rows, "batch_size": 16, "command": "python -m x --steps 200"}))
    notes = tmp_path / "notes.md"
    notes.write_text("Why: the notes.")
    for _ in range(2):
        assert card_main(["--equal-budget", str(first), str(longer), "--equal-budget-notes", str(notes),
                          "--out", str(card)]) == 0
    text = card.read_text()
    assert text.count(EQUAL_BUDGET_HEADING) == 1 and text.count("### 200 steps, seeds 0, 1: vtt, vtn") == 1
    first_table, sub = text.split("### 200 steps, seeds 0, 1: vtt, vtn")
    assert "| vtt | 0, 1 | 3 | 4 |" in first_table and "| vtt | 0, 1 | 200 | 16 |" in sub
    assert "Best on FDE@6s: **vtt** (4.10 ± 0.10 m)" in sub and "`python -m x --steps 200`" in sub
    assert sub.index("Why: the notes.") > sub.index("Best on FDE@6s") and "## Other" in text
    payload = json.loads(card.with_suffix(".json").read_text())
    assert payload["equal_budget"] == rows_with_data_hash(table["result"]) + longer_rows  # longer: no hash
    assert payload["equal_budget_run"]["failed"][0]["model"] == "bc"
    assert payload["equal_budget_longer_runs"] == [{"batch_size": 16, "command": "python -m x --steps 200"}]


def test_a_table_that_adds_seeds_is_a_subsection_and_its_shared_runs_are_one_row_each(table, tmp_path):
    card = tmp_path / "MODEL_CARD.md"
    card.write_text("# card\n")
    two = [{**_row(m, s, 4.0 + s), "steps": 200} for m in ("vtt", "vtn") for s in (0, 1)]
    three = two + [{**_row(m, 2, 4.5), "steps": 200} for m in ("vtt", "vtn")]
    files = [tmp_path / name for name in ("first.json", "two.json", "three.json")]
    for path, result in zip(files, (table["result"], {"rows": two}, {"rows": three}), strict=True):
        path.write_text(json.dumps(result))
    assert card_main(["--equal-budget", *map(str, files), "--out", str(card)]) == 0
    text = card.read_text()
    assert text.count("### 200 steps, seeds 0, 1: vtt, vtn") == 1 and "### 200 steps, seeds 0, 1, 2: vtt, vtn" in text
    rows = json.loads(card.with_suffix(".json").read_text())["equal_budget"]
    assert rows == rows_with_data_hash(table["result"]) + three  # the runs both later tables hold: once


def test_a_table_on_other_data_says_so_and_its_rows_keep_their_data_hash(tmp_path):
    card = tmp_path / "MODEL_CARD.md"
    card.write_text("# card\n")
    today = {"rows": [_row("vtt", 0, 4.0), _row("vtn", 0, 4.1)], "data_hash": "aaaa"}
    same = {"rows": [{**_row("vtt", 0, 3.9), "steps": 200}], "data_hash": "aaaa"}
    earlier = {"rows": [_row("vtt", 0, 4.5), _row("vtn", 0, 4.6)], "data_hash": "bbbb"}  # same runs, other data
    files = [tmp_path / name for name in ("today.json", "same.json", "earlier.json")]
    for path, result in zip(files, (today, same, earlier), strict=True):
        path.write_text(json.dumps(result))
    assert card_main(["--equal-budget", *map(str, files), "--out", str(card)]) == 0
    text = card.read_text()
    assert "### 200 steps, seeds 0: vtt\n" in text  # the same data: no remark
    assert "### 100 steps, seeds 0: vtt, vtn (other data: hash `bbbb`)" in text
    rows = json.loads(card.with_suffix(".json").read_text())["equal_budget"]
    assert [(r["model"], r["steps"], r["data_hash"], r["fde_6s_m"]) for r in rows] == [
        ("vtt", 100, "aaaa", 4.0), ("vtn", 100, "aaaa", 4.1), ("vtt", 200, "aaaa", 3.9),
        ("vtt", 100, "bbbb", 4.5), ("vtn", 100, "bbbb", 4.6)]


def test_only_equal_rows_count_as_one_run():
    shared, other_cache = _row("vtt", 0, 4.0), _row("vtt", 0, 4.3)  # same model, seed and steps, another result
    assert unique_runs([shared, _row("vtn", 0, 4.1), dict(shared), other_cache]) == [
        shared, _row("vtn", 0, 4.1), other_cache]


def _row(model: str, seed: int, fde_6s: float, svf: float | None = 1.0) -> dict:
    return {"model": model, "seed": seed, "steps": 100, "epochs": 2.5, "minutes": 10.0 + seed, "ade_3s_m": 1.0,
            "fde_3s_m": 2.0, "ade_6s_m": 3.0, "fde_6s_m": fde_6s, "crash_rate_3s_pct": 1.0,
            "crash_rate_6s_pct": 2.0 * (seed + 1), "offroad_rate_3s_pct": 0.0, "offroad_rate_6s_pct": 0.5,
            "svf_diff_pct": svf}


def test_mean_and_half_range_come_from_the_rows_and_the_verdict_from_the_numbers():
    rows = [_row("vtt", 0, 6.0), _row("vtt", 1, 7.0), _row("vtn", 0, 5.0), _row("vtn", 1, 5.4),
            _row("bc", 0, 9.0, None), _row("bc", 1, 8.0, None)]
    summary = equal_budget_summary(rows)
    assert summary["vtt"]["fde_6s_m"] == pytest.approx((6.5, 0.5))
    assert summary["vtn"]["fde_6s_m"] == pytest.approx((5.2, 0.2))
    assert summary["vtt"]["crash_rate_6s_pct"] == pytest.approx((3.0, 1.0))
    assert summary["bc"]["svf_diff_pct"] is None and summary["vtt"]["minutes"] == pytest.approx((10.5, 0.5))
    text = equal_budget_section({"rows": rows, "batch_size": 16, "seeds": [0, 1], "steps": 100})
    assert "| vtt | 0, 1 | 100 | 16 | 2.50 ± 0.00 | 10.5 ± 0.5 |" in text
    assert "6.50 ± 0.50" in text and "5.20 ± 0.20" in text and "| bc |" in text
    assert "Best on FDE@6s: **vtn** (5.20 ± 0.20 m)" in text
    assert "VTT is not the best at this budget" in text and "1.30 m (25 %) above vtn's" in text
    assert "larger than the seed spread (0.70 m)" in text
    # VTT ahead, by less than the spread
    close = [_row("vtt", 0, 5.0), _row("vtt", 1, 5.6), _row("vtn", 0, 5.2), _row("vtn", 1, 5.8)]
    text = equal_budget_section({"rows": close})
    assert "Best on FDE@6s: **vtt**" in text and "not the best" not in text
    assert "by 0.20 m, no more than the seed spread (0.60 m)" in text
    curves = {"vtt_s0": [{"step": 50, "fde_6s_m": 9.0}, {"step": 100, "fde_6s_m": 7.0}],
              "vtt_s1": [{"step": 50, "fde_6s_m": 8.0}, {"step": 100, "fde_6s_m": 6.0}]}
    text = equal_budget_section({"rows": rows, "val_curves": curves})
    assert "- vtt: 8.50 @ 50, 6.50 @ 100" in text and "- vtn:" not in text  # vtn has no curve here
    single = equal_budget_section({"rows": [_row("vtt", 0, 6.0), _row("vtn", 0, 5.0), _row("vtn", 1, 5.2)]})
    assert "with one seed of vtt no seed spread to compare with" in single
    uneven = equal_budget_section({"rows": [_row("vtt", 0, 5.0), {**_row("vtn", 0, 5.0), "steps": 90}]})
    assert "Not an equal budget" in uneven
