"""ONNX files derived from a checkpoint: exported (and quantised) once, reused while newer than the checkpoint.

Location: ``$XDG_CACHE_HOME/vtt_ros/onnx/<hash of the checkpoint path>/<stem>.onnx`` and ``<stem>.int8.onnx``
(never beside the checkpoint: no stray files in the source tree or an installed package). Files are written to a
temporary name and renamed, so concurrent nodes never read a half-written model. A cached file of an older graph
version (``vtt_ros.deploy.runtime.GRAPH_VERSION``, e.g. one without the ``vi_temperature`` input) is redone.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from vtt_ros.deploy.export import export_onnx
from vtt_ros.deploy.quantize import quantize_int8
from vtt_ros.deploy.runtime import GRAPH_VERSION, META_GRAPH_VERSION
from vtt_ros.deploy.split import SPLIT_KINDS, export_split, split_paths
from vtt_ros.train.checkpoint import CheckpointError, load_model, read_checkpoint

PRECISIONS = ("fp32", "int8")
DEFAULT_INT8_MODE = "dynamic"  # needs no calibration data at run time; `vtt-export --int8` does static too
SUFFIXES = {"fp32": ".onnx", "int8": ".int8.onnx"}


def cache_root() -> Path:
    """``$XDG_CACHE_HOME/vtt_ros/onnx`` (default ``~/.cache/vtt_ros/onnx``)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "vtt_ros" / "onnx"


def artifact_path(checkpoint: Path, precision: str) -> Path:
    """Where the ``precision`` ONNX file of ``checkpoint`` lives (it may not exist yet)."""
    name = checkpoint.stem + SUFFIXES[precision]
    digest = hashlib.sha1(str(checkpoint.resolve()).encode()).hexdigest()[:12]
    return cache_root() / digest / name


def _fresh(path: Path, source: Path) -> bool:
    """``path`` exists, is not older than ``source`` and was written by this graph version."""
    return path.is_file() and path.stat().st_mtime >= source.stat().st_mtime and graph_version(path) == GRAPH_VERSION


def graph_version(path: Path) -> str:
    """The ``vtt_ros.graph_version`` metadata of an ONNX file ('1' when absent: exported before versioning)."""
    import onnx

    props = onnx.load(str(path), load_external_data=False).metadata_props
    return next((p.value for p in props if p.key == META_GRAPH_VERSION), "1")


def onnx_for_checkpoint(checkpoint: Path | str, precision: str = "fp32") -> Path:
    """Path of an up-to-date ``precision`` ('fp32' | 'int8') ONNX export of ``checkpoint`` (made if needed)."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, not '{precision}'")
    checkpoint = Path(checkpoint)
    if not checkpoint.is_file():
        raise CheckpointError(f"no checkpoint at {checkpoint}")
    fp32 = artifact_path(checkpoint, "fp32")
    if not _fresh(fp32, checkpoint):
        _export(checkpoint, fp32)
    if precision == "fp32":
        return fp32
    int8 = artifact_path(checkpoint, "int8")
    if not _fresh(int8, fp32):
        _quantise(fp32, int8)
    return int8


def _temporary(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    return path.with_name(f".{path.stem}.{os.getpid()}.tmp.onnx")


def _export(checkpoint: Path, out: Path) -> None:
    model, _, bev_cfg, _ = load_model(checkpoint)
    tmp = _temporary(out)
    export_onnx(model, bev_cfg, tmp)
    tmp.replace(out)


def _quantise(fp32: Path, out: Path) -> None:
    tmp = _temporary(out)
    quantize_int8(fp32, tmp, DEFAULT_INT8_MODE)
    tmp.replace(out)


SPLIT_SUFFIXES = {"fp32": ".head.onnx", "int8": ".int8.head.onnx"}


def split_onnx_for_checkpoint(checkpoint: Path | str, precision: str = "fp32") -> Path | None:
    """Head file of an up-to-date split export (``vtt_ros.deploy.split``; the tail is its sibling) of
    ``checkpoint``, made if needed; None for model kinds that are not split (the one-graph file serves them)."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, not '{precision}'")
    checkpoint = Path(checkpoint)
    if not checkpoint.is_file():
        raise CheckpointError(f"no checkpoint at {checkpoint}")
    if read_checkpoint(checkpoint)["model_config"]["kind"] not in SPLIT_KINDS:
        return None
    digest_dir = artifact_path(checkpoint, "fp32").parent
    fp32 = split_paths(digest_dir / (checkpoint.stem + SPLIT_SUFFIXES["fp32"]))
    if not all(_fresh(path, checkpoint) for path in fp32):
        _export_split(checkpoint, fp32[0])
    if precision == "fp32":
        return fp32[0]
    int8 = split_paths(digest_dir / (checkpoint.stem + SPLIT_SUFFIXES["int8"]))
    for source, target in zip(fp32, int8, strict=True):
        if not _fresh(target, source):
            _quantise(source, target)
    return int8[0]


def _export_split(checkpoint: Path, head: Path) -> None:
    model, _, bev_cfg, _ = load_model(checkpoint)
    tmp_head = head.with_name(f".{os.getpid()}.{head.name}")  # ends in .head.onnx, as export_split wants
    written = export_split(model, bev_cfg, tmp_head)
    for tmp, final in zip(written, split_paths(head), strict=True):
        tmp.replace(final)
