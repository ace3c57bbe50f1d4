"""Deployment (ROS-free): ONNX export, int8 quantisation, onnxruntime sessions.

- :mod:`vtt_ros.deploy.graph`: an export-friendly view of a planner model (soft VI / SVF as fixed convolutions).
- :mod:`vtt_ros.deploy.export`: ``export_onnx``, ``check_parity`` and the ``vtt-export`` command.
- :mod:`vtt_ros.deploy.quantize`: ``quantize_int8`` (onnxruntime dynamic or static with calibration).
- :mod:`vtt_ros.deploy.runtime`: ``OnnxPlanner`` (one onnxruntime session + the configs stored in the file).
- :mod:`vtt_ros.deploy.split`: the split export (head graph -> fused soft VI -> tail graph) and its planner.
- :mod:`vtt_ros.deploy.artifacts`: cached ONNX files per checkpoint.

Layering: deploy imports model / train (checkpoints, the sample cache) only; planning's backends and
``vtt_ros.planning.evaluate`` sit above it. ``onnx`` / ``onnxruntime`` are imported inside the functions that
need them (heavy; the torch runtime, planner_node's default, never loads them). The ``vtt-export`` command line
is :mod:`vtt_ros.deploy.export_cli` (argparse only, so that --help is fast); its work is ``export.run``.
"""

DEFAULT_OPSET = 17  # onnxruntime >= 1.14 runs it; LayerNormalization is native from 17
