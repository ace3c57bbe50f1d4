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
INPUT_NAMES = ("bev", "states")


def session_options(num_threads: int = 1) -> object:
    """``onnxruntime.SessionOptions``: ``num_threads`` intra-op threads, sequential execution, full graph opts."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = max(1, int(num_threads))
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    return options


class OnnxPlanner:
    """One onnxruntime CPU session of an exported planner.

    ``run(bev uint8 [B, C, H, W], states float32 [B, S])`` -> dict output name -> array (batch = the export's, 1).
    """

    def __init__(self, path: Path | str, num_threads: int = 1) -> None:
        import onnxruntime as ort

        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"no ONNX model at {self.path}")
        self.session = ort.InferenceSession(str(self.path), session_options(num_threads),
                                            providers=["CPUExecutionProvider"])
        meta = self.session.get_modelmeta().custom_metadata_map
        if META_MODEL_CONFIG not in meta or META_BEV_CONFIG not in meta:
            raise ValueError(f"{self.path} was not written by vtt-export (no vtt_ros metadata)")
        self.model_cfg = ModelConfig.from_dict(json.loads(meta[META_MODEL_CONFIG]))
        self.bev_cfg = BevConfig.from_dict(json.loads(meta[META_BEV_CONFIG]))
        self.precision = meta.get(META_PRECISION, "fp32")
        self.output_names = tuple(o.name for o in self.session.get_outputs())

    def run(self, bev: np.ndarray, states: np.ndarray) -> dict[str, np.ndarray]:
        feeds = {"bev": np.ascontiguousarray(bev, dtype=np.uint8),
                 "states": np.ascontiguousarray(states, dtype=np.float32)}
        return dict(zip(self.output_names, self.session.run(None, feeds), strict=True))
