"""Hybrid planner (ROS-free): proposals scored with rules and VTT's learned temporal cost maps, PDM style.

One small module per stage: :mod:`.lanes` (lane graph derived geometrically from a ``LaneMap``),
:mod:`.proposals` (lane-following IDM proposals, the VTT plan, the previous plan, stops, all rolled out through
the kinematic bicycle), :mod:`.forecast` (objects follow their lane), :mod:`.scorer` (one vectorised function
per term), :mod:`.select` (best admissible proposal, no latched veto), :mod:`.planner` (:class:`HybridPlanner`).
"""

from vtt_ros.planning.hybrid.planner import HybridConfig, HybridPlan, HybridPlanner
from vtt_ros.planning.hybrid.scorer import ScoreWeights

__all__ = ["HybridConfig", "HybridPlan", "HybridPlanner", "ScoreWeights"]
