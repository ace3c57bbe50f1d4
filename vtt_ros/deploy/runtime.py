"""onnxruntime sessions for exported planners; the configs travel inside the ``.onnx`` file (metadata)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vtt_ros.bev import BevConfig
from vtt_ros.model.config import ModelConfig

META_MODEL_CONFIG = "vtt_ros.model_config"
META_BEV_CONFIG = "vtt_ros.bev_config"
META_PRECISION = "vtt_ros.precision"  # fp32 | int8-dynamic | int8-static
META_GRAPH_VERSION = "vtt_ros.graph_version"
# 2: ``vi_temperature`` is a graph input (1: fixed at 1.0; files without the key are version 1)
GRAPH_VERSION = "2"
INPUT_NAMES = ("bev", "states")
TEMPERATURE_INPUT = "vi_temperature"  # float32 [1], soft-VI temperature (models with a soft VI, version >= 2)


def session_options(num_threads: int = 1) -> object:
    """``onnxruntime.SessionOptions``: ``num_threads`` intra-op threads, sequential execution, full graph opts."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = max(1, int(num_threads))
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    return options


def set_metadata(proto: object, values: dict[str, str]) -> None:
    """Insert / replace ``metadata_props`` entries of an ``onnx.ModelProto``."""
    kept = [p for p in proto.metadata_props if p.key not in values]
    del proto.metadata_props[:]
    proto.metadata_props.extend(kept)
    for key, value in values.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value


def read_metadata(session: object, path: Path) -> tuple[ModelConfig, BevConfig, str, int]:
    """(model config, BEV config, precision, graph version) from a vtt_ros ONNX file's metadata."""
    meta = session.get_modelmeta().custom_metadata_map
    if META_MODEL_CONFIG not in meta or META_BEV_CONFIG not in meta:
        raise ValueError(f"{path} was not written by vtt-export (no vtt_ros metadata)")
    # files exported before ModelConfig held its BevConfig store flat geometry fields: folded into the BEV config
    model_cfg = ModelConfig.from_dict(json.loads(meta[META_MODEL_CONFIG]),
                                      BevConfig.from_dict(json.loads(meta[META_BEV_CONFIG])))
    return model_cfg, model_cfg.bev, meta.get(META_PRECISION, "fp32"), int(meta.get(META_GRAPH_VERSION, "1"))


class OnnxPlanner:
    """One onnxruntime CPU session of an exported planner.

    ``run(bev uint8 [B, C, H, W], states float32 [B, S], temperature=None)`` -> dict output name -> array
    (batch = the export's, 1). ``temperature`` feeds ``vi_temperature`` (default 1); a graph without that input
    (no soft VI, or exported before graph version 2) runs only at 1 and raises ValueError for anything else.
    """

    def __init__(self, path: Path | str, num_threads: int = 1) -> None:
        import onnxruntime as ort

        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"no ONNX model at {self.path}")
        self.session = ort.InferenceSession(str(self.path), session_options(num_threads),
                                            providers=["CPUExecutionProvider"])
        self.model_cfg, self.bev_cfg, self.precision, self.graph_version = read_metadata(self.session, self.path)
        self.output_names = tuple(o.name for o in self.session.get_outputs())
        self.has_temperature = TEMPERATURE_INPUT in {i.name for i in self.session.get_inputs()}

    def fixed_temperature_reason(self) -> str:
        """Why this graph cannot take a temperature other than 1 (for error messages)."""
        if self.model_cfg.kind == "bc":
            return f"{self.path}: model kind 'bc' has no soft VI (no '{TEMPERATURE_INPUT}' input)"
        return (f"{self.path} has the soft-VI temperature fixed at 1.0 (graph version {self.graph_version}, "
                f"exported before '{TEMPERATURE_INPUT}' became an input); re-export it with vtt-export")

    def run(self, bev: np.ndarray, states: np.ndarray, temperature: float | None = None) -> dict[str, np.ndarray]:
        feeds = {"bev": np.ascontiguousarray(bev, dtype=np.uint8),
                 "states": np.ascontiguousarray(states, dtype=np.float32)}
        if self.has_temperature:
            feeds[TEMPERATURE_INPUT] = np.array([1.0 if temperature is None else temperature], np.float32)
        elif temperature is not None and float(temperature) != 1.0:
            raise ValueError(self.fixed_temperature_reason())
        return dict(zip(self.output_names, self.session.run(None, feeds), strict=True))
