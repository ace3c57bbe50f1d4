"""vtt-train --config params/train_*.yaml: expert logs -> sample cache -> a trained checkpoint.

Works single-process or under torchrun (torchrun --nproc-per-node 2 -m vtt_ros.train_cli --config ...,
gloo on CPU). The cache is built (once) from the manifest when it is missing or stale. Checkpoints go to the
config's out_dir; --ship also writes best.pt without optimiser state as OUT_DIR/shipped.pt, and only
--ship-into-package replaces the package's own checkpoint (vtt_ros/resources/vtt_default.pt).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from vtt_ros.cli_format import HelpFormatter

if TYPE_CHECKING:
    from vtt_ros.logs.dataset import CacheSettings
    from vtt_ros.train.config import TrainConfig

# torch, yaml and the data code are imported inside the functions: vtt-train --help stays fast.
SHIPPED_NAME = "shipped.pt"  # what --ship writes into the config's out_dir


def _settings(cfg: TrainConfig) -> CacheSettings:
    """The cache the model of ``cfg`` reads: its BEV preset and its dynamic states (``model_overrides``
    ``state_names``; the legacy 7 by default)."""
    from vtt_ros.bev import bev_preset
    from vtt_ros.logs.dataset import default_settings
    from vtt_ros.model.config import ModelConfig

    model_cfg = ModelConfig.from_bev_config(bev_preset(cfg.data.bev_preset), cfg.model_preset, kind=cfg.model_kind,
                                            **cfg.model_overrides)
    return default_settings(cfg.data.bev_preset, cfg.data.augment_probability, model_cfg.state_names,
                            cfg.data.slow_probability)


def ensure_cache(cfg: TrainConfig, rank: int) -> str:
    """Build the cache on rank 0 (others wait for it); returns the data hash."""
    from vtt_ros.logs.dataset import build_cache
    from vtt_ros.train.cache import data_hash, read_index

    manifest = Path(cfg.data.manifest)
    if not manifest.is_file():
        raise FileNotFoundError(f"no manifest at {manifest}: generate logs first (vtt-data generate --out ...)")
    settings = _settings(cfg)
    expected = data_hash(manifest.read_text(), dataclasses.asdict(settings))
    cache = Path(cfg.data.cache_dir)
    if rank == 0:
        build_cache(manifest, cache, settings, workers=2)
    else:
        while (read_index(cache) or {}).get("data_hash") != expected:
            time.sleep(2.0)
    return expected


def apply_overrides(values: dict, overrides: list[str]) -> dict:
    """``a.b=value`` strings (YAML-parsed values) onto a nested dict."""
    import yaml

    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep:
            raise ValueError(f"--set expects key=value, got '{item}'")
        node = values
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = yaml.safe_load(text)
    return values


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of vtt-train (imports nothing beyond argparse)."""
    parser = argparse.ArgumentParser(prog="vtt-train", description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument("--config", required=True, help="training YAML, e.g. params/train_default.yaml")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config entry, e.g. --set optim.epochs=2 --set model_kind=vtn (repeatable)")
    parser.add_argument("--no-resume", action="store_true", help="start over even if out_dir has last.pt")
    parser.add_argument("--ship", action="store_true",
                        help=f"after training, export best.pt without optimiser state to OUT_DIR/{SHIPPED_NAME}")
    parser.add_argument("--ship-into-package", action="store_true",
                        help="after training, export best.pt over the package's shipped checkpoint "
                             "(vtt_ros/resources/vtt_default.pt, what every node loads by default)")
    return parser


def ship(best: Path, out_dir: Path, into_package: bool) -> Path:
    """Export ``best`` (no optimiser state) to ``out_dir``/shipped.pt, or over the package's default checkpoint
    when ``into_package``; returns the path written."""
    from vtt_ros.train.checkpoint import DEFAULT_CHECKPOINT, export_checkpoint

    target = DEFAULT_CHECKPOINT if into_package else out_dir / SHIPPED_NAME
    size = export_checkpoint(best, target)
    print(f"shipped {target} ({size / 1e6:.1f} MB)")
    return target


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    import yaml

    from vtt_ros.logs.reader import LogError
    from vtt_ros.train.config import TrainConfig
    from vtt_ros.train.loop import train

    rank = int(os.environ.get("RANK", "0"))
    try:
        values = yaml.safe_load(Path(args.config).read_text()) or {}
        cfg = TrainConfig.from_dict(apply_overrides(values, args.set))
        hash_ = ensure_cache(cfg, rank)
        summary = train(cfg, hash_, resume=not args.no_resume)
    except (FileNotFoundError, ValueError, LogError) as err:
        print(f"vtt-train: error: {err}", file=sys.stderr)
        return 1
    if rank == 0:
        out = Path(cfg.out_dir)
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        print(f"trained {summary['step']} steps, {summary['epoch']} epochs; best fde_6s "
              f"{summary['best_fde_6s_m']:.2f} m; checkpoints in {out}")
        if args.ship or args.ship_into_package:
            ship(out / "best.pt", out, args.ship_into_package)
    return 0


if __name__ == "__main__":
    sys.exit(main())
