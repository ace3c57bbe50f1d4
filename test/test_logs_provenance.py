"""The generator record of a data set: its code hash follows the generator's sources, not the data hash."""

import json
import shutil
from pathlib import Path

from vtt_ros.logs.provenance import (
    GENERATOR_SOURCES,
    describe_generator,
    generator_code_hash,
    generator_source_files,
    generator_version,
)
from vtt_ros.train.cache import data_hash

ROOT = Path(__file__).resolve().parents[1]


def _copy_sources(dest: Path) -> None:
    for name in GENERATOR_SOURCES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def test_the_code_hash_changes_with_a_generator_source_and_not_with_other_code(tmp_path):
    _copy_sources(tmp_path)
    before = generator_code_hash(tmp_path)
    assert before == generator_code_hash(ROOT) and len(before) == 16
    (tmp_path / "vtt_ros" / "train").mkdir()
    (tmp_path / "vtt_ros" / "train" / "loop.py").write_text("# training is not the generator\n")
    assert generator_code_hash(tmp_path) == before
    expert = tmp_path / "vtt_ros" / "traj" / "feasible.py"
    expert.write_text(expert.read_text() + "\n# an edit to the expert\n")
    assert generator_code_hash(tmp_path) != before
    names = {p.relative_to(ROOT).as_posix() for p in generator_source_files(ROOT)}
    assert {"vtt_ros/logs/writer.py", "vtt_ros/sim/world.py", "msg_adapters/__init__.py"} <= names
    assert not any(n.startswith("vtt_ros/train/") or n == "vtt_ros/logs/cli.py" for n in names)


def test_the_generator_record_names_versions_and_leaves_the_data_hash_alone():
    record = generator_version()
    assert set(record) == {"vtt_ros", "sumo", "code"} and record["sumo"] != "unknown"
    assert describe_generator(record) == f"vtt_ros {record['vtt_ros']}, SUMO {record['sumo']}, code {record['code']}"
    assert "not recorded" in describe_generator(None)
    manifest = {"seed": 7, "logs": [{"log": "logs/a", "duration_s": 20.0}], "maps": {}}
    old_text = json.dumps(manifest, indent=2, sort_keys=True)  # as write_manifest wrote it before the record
    new_text = json.dumps({**manifest, "generator": record}, indent=2, sort_keys=True)
    other_data = json.dumps({**manifest, "seed": 8, "generator": record}, indent=2, sort_keys=True)
    settings = {"bev": {"size": 8}}
    assert data_hash(new_text, settings) == data_hash(old_text, settings)
    assert data_hash(other_data, settings) != data_hash(new_text, settings)
