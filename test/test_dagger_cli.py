"""``vtt-dagger`` end to end on a sample bag world: one tiny round (rollout, relabel, aggregate, fine-tune); its
rollouts in processes of their own, several at a time or as tasks on a local Ray cluster, the same results."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from vtt_ros.dagger.aggregate import check_no_leak
from vtt_ros.dagger.cli import main
from vtt_ros.logs.reader import read_log
from vtt_ros.train.cache import CacheEntry, load_samples, save_samples, write_index
from vtt_ros.train.checkpoint import DEFAULT_CHECKPOINT, load_model, read_checkpoint
from vtt_ros.train.samples import SampleSpec, build_samples

BAGS = Path(__file__).resolve().parents[1] / "bags"
# the three sample bags share one map; for this test car_following is on a training map and lane_change on a
# validation map, so the round must drive the first and never the second
LOGS = {"car_following": ("sample_grid", "train"), "lane_change": ("sample_val", "val")}


@pytest.fixture(scope="module")
def expert(tmp_path_factory):
    """An expert cache with the inputs of the policy fine-tuned (the shipped checkpoint's BEV and states)."""
    _model, policy_cfg, policy_bev, _meta = load_model(DEFAULT_CHECKPOINT)
    root = tmp_path_factory.mktemp("expert")
    entries, cache_entries = [], []
    cache = root / "cache"
    for name, (map_id, split) in LOGS.items():
        log = read_log(BAGS / name)
        entries.append({"log": os.path.relpath(BAGS / name, root), "map_id": map_id, "split": split,
                        "duration_s": log.duration_s, "scenario_types": log.scenario_types, "target": "straight"})
        samples = build_samples(log.lane_map, log.route, log.ego, log.objects, log.lights, policy_bev,
                                SampleSpec(), state_names=policy_cfg.state_names)
        save_samples(cache / f"{name}.npz", samples)
        cache_entries.append(CacheEntry(entries[-1]["log"], map_id, split, len(samples["stamp_ns"]), f"{name}.npz",
                                        log.scenario_types))
    write_index(cache, "sampleexpert0001", {"bev": policy_bev.to_dict(), "state_names": list(policy_cfg.state_names)},
                cache_entries)
    manifest = {"seed": 7, "maps": {m: {"split": s} for m, s in LOGS.values()}, "logs": entries}
    (root / "manifest.json").write_text(json.dumps(manifest))
    return root


def _argv(expert: Path, out: Path, *extra: str) -> list[str]:
    return ["--checkpoint", str(DEFAULT_CHECKPOINT), "--rounds", "1", "--out", str(out),
            "--manifest", str(expert / "manifest.json"), "--cache", str(expert / "cache"), "--logs", "5",
            "--max-seconds", "4", "--sensor-range-m", "50", "--max-steps", "1", "--train-limit", "16",
            "--val-limit", "8", "--val-batches", "1", *extra]


@pytest.fixture(scope="module")
def one_round(expert, tmp_path_factory):
    """One round run one rollout at a time (the reference of the fanned-out runs); its output folder."""
    out = tmp_path_factory.mktemp("dagger") / "sequential"
    threads = torch.get_num_threads()  # the CLI sets --threads; the other tests get theirs back
    try:
        assert main(_argv(expert, out)) == 0
    finally:
        torch.set_num_threads(threads)
    return out


def test_one_round_drives_training_maps_relabels_and_fine_tunes(expert, one_round, single_torch_thread):
    out = one_round
    argv = _argv(expert, out)
    state = json.loads((out / "dagger.json").read_text())
    (record,) = state["rounds"]
    assert record["round"] == 1 and record["logs"] == 1 and record["steps"] == 1 and record["dagger_samples"] > 0

    # the relabelled log: expert-log format, marked, on the training map; the validation map was never driven
    assert sorted(p.name for p in (out / "round_1" / "logs").iterdir()) == ["car_following"]
    log = read_log(out / "round_1" / "logs" / "car_following")
    assert log.metadata["source"] == "dagger" and len(log.ego) == 41
    manifest = json.loads((out / "manifest.json").read_text())
    dagger = [e for e in manifest["logs"] if e.get("source") == "dagger"]
    assert [(e["map_id"], e["split"], e["round"]) for e in dagger] == [("sample_grid", "train", 1)]
    assert (out / dagger[0]["log"]).resolve() == (out / "round_1" / "logs" / "car_following").resolve()
    check_no_leak(manifest)
    index = json.loads((out / "round_1" / "cache" / "index.json").read_text())
    assert {(e["map_id"], e["split"]) for e in index["logs"]} == {("sample_grid", "train"), ("sample_val", "val")}

    # the fine-tuned policy: loadable, with provenance, and trained (weights moved from the input's)
    model, _cfg, _bev, meta = load_model(record["checkpoint"])
    assert meta["dagger"]["round"] == 1 and meta["dagger"]["parent"] == str(DEFAULT_CHECKPOINT)
    before = read_checkpoint(DEFAULT_CHECKPOINT)["state_dict"]
    after = model.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before)

    # a second call resumes: nothing is redone
    stamp = Path(record["checkpoint"]).stat().st_mtime_ns
    assert main(argv) == 0
    assert Path(record["checkpoint"]).stat().st_mtime_ns == stamp


def _round_plan(expert: Path, out: Path, workers: int) -> object:
    from vtt_ros.dagger.finetune import FinetuneSettings
    from vtt_ros.dagger.relabel import RelabelConfig
    from vtt_ros.dagger.rollout import RolloutConfig
    from vtt_ros.dagger.rounds import RoundPlan

    return RoundPlan(out=out, manifest_path=expert / "manifest.json", expert_cache=expert / "cache", logs=None,
                     rollout=RolloutConfig(max_s=3.0, sensor_range_m=50.0), relabel=RelabelConfig(),
                     finetune=FinetuneSettings(), threads=1, seed=0, control=False, workers=workers)


def _without_wall_clock(results: list[dict]) -> list[dict]:
    return [{**r, "entry": {k: v for k, v in r["entry"].items() if not k.startswith("wall")}} for r in results]


def test_rollouts_on_two_workers_equal_one_worker_and_a_failed_rollout_is_reported(tmp_path):
    """Each rollout in a process of its own: two at a time give what one at a time gives (entries, relabelled
    samples); a log that cannot be read fails in its process, is reported and left out, the others kept."""
    from vtt_ros.dagger.rounds import collect_round

    expert = tmp_path / "expert"
    (expert / "broken").mkdir(parents=True)
    (expert / "broken" / "metadata.yaml").write_text("not a rosbag2 metadata file\n")
    entries = [{"log": os.path.relpath(BAGS / name, expert), "map_id": "sample_grid", "split": "train",
                "duration_s": 4.0, "scenario_types": [], "target": "straight"}
               for name in ("car_following", "signalised_left_turn")]
    got = {}
    for workers in (1, 2):  # the broken log only in the second run (a process less)
        manifest = {"seed": 7, "maps": {"sample_grid": {"split": "train"}},
                    "logs": entries + ([{**entries[0], "log": "broken"}] if workers == 2 else [])}
        (expert / "manifest.json").write_text(json.dumps(manifest))
        results, failed = collect_round(_round_plan(expert, tmp_path / f"w{workers}", workers), 1,
                                        DEFAULT_CHECKPOINT, manifest)
        assert [Path(r["entry"]["source_log"]).name for r in results] == ["car_following", "signalised_left_turn"]
        got[workers] = results
    [fail] = failed
    assert fail["log"] == "broken" and fail["attempts"] == 1 and "LogError" in fail["reason"]  # not retried
    assert _without_wall_clock(got[2]) == [
        {**r, "samples_file": r["samples_file"].replace(f"{tmp_path}/w1", f"{tmp_path}/w2")}
        for r in _without_wall_clock(got[1])]
    for one, two in zip(got[1], got[2], strict=True):
        a, b = load_samples(Path(one["samples_file"])), load_samples(Path(two["samples_file"]))
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


@pytest.fixture(scope="module")
def ray_cluster():
    import ray  # the dev install (make test) has the extra

    # started as a CI script's background job starts it: with SIGINT ignored, which raylet and its workers inherit
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    finally:
        signal.signal(signal.SIGINT, previous)
    yield ray
    ray.shutdown()


def _relabelled(out: Path) -> tuple[dict, dict]:
    """A one-round output's manifest (without the wall-clock figures) and its relabelled samples by log."""
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["logs"] = [{k: v for k, v in e.items() if not k.startswith("wall")} for e in manifest["logs"]]
    samples = {p.stem: load_samples(p) for p in sorted((out / "round_1" / "samples").glob("*.npz"))}
    return manifest, samples


def test_rollouts_on_a_local_ray_cluster_equal_the_sequential_run_and_a_failed_one_is_reported(
        expert, one_round, ray_cluster, tmp_path):
    """vtt-dagger --ray-address auto: the same relabelled logs, manifest and samples as one rollout at a time; a
    log that cannot be read fails in its Ray task and is reported as it is locally (not retried)."""
    from vtt_ros.dagger.rounds import collect_round

    out = one_round.parent / "ray"  # beside the sequential run: the same relative paths in the manifest
    assert main(_argv(expert, out, "--ray-address", "auto")) == 0
    assert ray_cluster.is_initialized()  # the CLI ran on this process's connection and left it open
    # as Ray tasks: no local job process ran (those keep their logs in round_k/jobs)
    assert (one_round / "round_1" / "jobs").is_dir() and not (out / "round_1" / "jobs").exists()
    (sequential,), (record,) = (json.loads((o / "dagger.json").read_text())["rounds"] for o in (one_round, out))
    assert "failed_rollouts" not in record
    assert {k: record[k] for k in ("logs", "dagger_samples", "data_hash")} == {
        k: sequential[k] for k in ("logs", "dagger_samples", "data_hash")}
    (manifest, samples), (want_manifest, want_samples) = _relabelled(out), _relabelled(one_round)
    assert manifest == want_manifest and list(samples) == list(want_samples) == ["car_following"]
    for name, arrays in samples.items():
        want = want_samples[name]
        assert arrays.keys() == want.keys() and all(np.array_equal(arrays[k], want[k]) for k in want)

    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "metadata.yaml").write_text("not a rosbag2 metadata file\n")
    broken = {"seed": 7, "maps": {"sample_grid": {"split": "train"}},
              "logs": [{"log": "broken", "map_id": "sample_grid", "split": "train", "duration_s": 4.0,
                        "scenario_types": [], "target": "straight"}]}
    (tmp_path / "manifest.json").write_text(json.dumps(broken))
    plan = _round_plan(tmp_path, tmp_path / "out", 1)
    plan.ray_address = "auto"
    results, [fail] = collect_round(plan, 1, DEFAULT_CHECKPOINT, broken)
    assert results == [] and fail["log"] == "broken" and fail["attempts"] == 1 and "LogError" in fail["reason"]
    assert not (tmp_path / "out" / "round_1" / "jobs").exists()


class _SleepingTask:
    """A rollout task whose job process sleeps (unpickling it calls ``time.sleep``): a rollout that lasts."""

    name = "sleeping"

    def __reduce__(self):
        return time.sleep, (600.0,)


def _descends_from_this_process(pid: int) -> bool:
    while pid > 1:
        if pid == os.getpid():
            return True
        try:
            pid = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            return False
    return False


def _alive(pid: int) -> bool:
    """The process exists and has not exited (an exited one its parent has not reaped yet is a zombie, 'Z')."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def _rollout_job_pids() -> list[int]:
    """This test's rollout job processes that run their task (started by this process's Ray cluster, and with
    the job's SIGTERM handler set: past their imports)."""
    pids = []
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            args = (status.parent / "cmdline").read_bytes().split(b"\0")
            fields = dict(line.split(":", 1) for line in status.read_text().splitlines())
        except OSError:
            continue
        pid = int(status.parent.name)
        if (b"vtt_ros.dagger.rollout_job" in args and int(fields["SigCgt"], 16) & (1 << (signal.SIGTERM - 1))
                and _descends_from_this_process(pid)):
            pids.append(pid)
    return pids


def test_ctrl_c_during_ray_rollouts_stops_their_job_processes(ray_cluster, monkeypatch):
    """Ctrl-C while a rollout runs as a Ray task: the task is cancelled and its job process stopped by its
    Ctrl-C at once (not when the rollout would have ended, nor killed after the grace period). The cluster was
    started with SIGINT ignored, as from a background CI run (its workers inherit that; ray.cancel's
    KeyboardInterrupt then did nothing until the task restored the handler)."""
    from vtt_ros import fanout
    from vtt_ros.dagger.rounds import ROLLOUT_RUNNER

    pool = fanout.RayPool("auto", ROLLOUT_RUNNER)
    poll, seen, pressed = pool.poll, [], []
    earlier = set(_rollout_job_pids())  # an earlier test's job still exiting is not this test's job

    def poll_then_ctrl_c():  # Ctrl-C in the driver once the job process runs its task
        seen.extend(pid for pid in _rollout_job_pids() if pid not in earlier)
        if seen or time.monotonic() > deadline:
            pressed.append(time.monotonic())
            raise KeyboardInterrupt
        return poll()

    monkeypatch.setattr(pool, "poll", poll_then_ctrl_c)
    deadline = time.monotonic() + 90
    with pytest.raises(KeyboardInterrupt):
        fanout.run_tasks([_SleepingTask()], pool, progress=False)
    assert seen, "the rollout's job process did not start"
    # ray.wait may see the cancelled task before its job process has finished its own Ctrl-C (the driver does not
    # wait for processes on other nodes): give it until half the grace period, which a kill would not meet
    while any(_alive(pid) for pid in seen) and time.monotonic() - pressed[0] < fanout.STOP_GRACE_S / 2:
        time.sleep(0.05)
    stopped_s = time.monotonic() - pressed[0]
    left = [(pid, Path(f"/proc/{pid}/stat").read_text()[:120]) for pid in seen if _alive(pid)]
    assert not left, f"still running {stopped_s:.1f} s after Ctrl-C: {left} (earlier job processes: {earlier})"
    assert stopped_s < fanout.STOP_GRACE_S / 2
