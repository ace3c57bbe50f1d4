"""BEV raster geometry and channel layout (ROS-free)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

from vtt_ros.scene import VehicleGeometry

STATIC_CHANNELS = ("drivable_area", "centerlines", "boundaries", "stop_lines", "crosswalks")
SPEED_LIMIT_CHANNEL = "speed_limits"  # after the static channels when BevConfig.speed_limit_channel is on
# Fields that choose channels (not raster geometry): a model may read a subset of the node's channels by name
CHANNEL_OPTIONS = ("speed_limit_channel", "speed_limit_max_mps")


@dataclass
class BevConfig:
    """Ego-centric raster: ego rear axle at pixel (``ego_row``, ``ego_col``), heading up, left is left.

    Pixel (r, c) centre sits at ego-frame x = (ego_row - r) * resolution_m, y = (ego_col - c) * resolution_m.
    Defaults are the paper's: 512 x 512 at 0.2 m/px, 72.4 m ahead, 30 m behind, 51.2 m to each side.

    ``speed_limit_channel`` adds the channel ``speed_limits`` (each lane's limit, scaled by
    ``speed_limit_max_mps``; see :mod:`vtt_ros.bev.rasterizer`). Off by default (the layout that caches and older
    checkpoints are keyed on); the nodes turn it on (preset ``fast_limits``: the shipped checkpoint reads it).
    """

    height_px: int = 512
    width_px: int = 512
    resolution_m: float = 0.2
    ego_row: int = 362
    ego_col: int = 256
    history_s: float = 2.0  # obstacle history span
    history_step_s: float = 0.5  # one obstacle channel per step: 0, -0.5, ... -2.0 s
    goal_block_px: int = 8  # goal-region mask resolution (low definition on purpose)
    goal_dilate_blocks: int = 1  # goal region = block of the route's exit/end point +- this many blocks
    light_lookahead_m: float = 60.0  # stop lines farther than this do not set the traffic-light state
    speed_limit_channel: bool = False  # draw the 'speed_limits' channel
    speed_limit_max_mps: float = 40.0  # limit drawn as 255 (and the cap of the speed_limit_mps state), m/s
    vehicle: VehicleGeometry = field(default_factory=VehicleGeometry)

    def __post_init__(self) -> None:
        if isinstance(self.vehicle, dict):
            self.vehicle = VehicleGeometry(**self.vehicle)
        self.validate()

    def validate(self) -> None:
        """Raise ValueError with a reason when the geometry is inconsistent."""
        problems = []
        if not (8 <= self.height_px <= 4096 and 8 <= self.width_px <= 4096):
            problems.append(f"raster size {self.height_px}x{self.width_px} outside 8..4096 px")
        if not (0.01 <= self.resolution_m <= 10.0):
            problems.append(f"resolution_m {self.resolution_m} outside 0.01..10")
        if not (0 <= self.ego_row < self.height_px and 0 <= self.ego_col < self.width_px):
            problems.append(f"ego pixel ({self.ego_row}, {self.ego_col}) is outside the raster")
        if self.history_step_s <= 0 or self.history_s < 0:
            problems.append("history_step_s must be > 0 and history_s >= 0")
        if self.goal_block_px < 1 or self.goal_dilate_blocks < 0:
            problems.append("goal_block_px must be >= 1 and goal_dilate_blocks >= 0")
        if not (1.0 <= self.speed_limit_max_mps <= 200.0):
            problems.append(f"speed_limit_max_mps {self.speed_limit_max_mps} outside 1..200")
        if problems:
            raise ValueError("invalid BEV config: " + "; ".join(problems))

    @property
    def history_offsets_s(self) -> list[float]:
        """Ages of the obstacle channels in seconds, newest first: [0.0, 0.5, ...]."""
        n = int(round(self.history_s / self.history_step_s)) + 1
        return [round(k * self.history_step_s, 6) for k in range(n)]

    @property
    def channel_names(self) -> list[str]:
        """Channel order of the raster ``[C, H, W]``."""
        obstacles = [f"obstacles_t-{age:.1f}s" for age in self.history_offsets_s]
        limits = [SPEED_LIMIT_CHANNEL] if self.speed_limit_channel else []
        return [*STATIC_CHANNELS, *limits, *obstacles, "ego", "goal"]

    @property
    def num_channels(self) -> int:
        return len(self.channel_names)

    def channel_index(self, name: str) -> int:
        """Index of a channel by name, e.g. ``'goal'``."""
        return self.channel_names.index(name)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict; the channel options are written only when not at their defaults, so that the dicts of the
        shipped layout (checkpoints, ONNX metadata, the cache's data hash) stay what they were before them."""
        values = asdict(self)
        for name in CHANNEL_OPTIONS:
            if values[name] == _CHANNEL_OPTION_DEFAULTS[name]:
                del values[name]
        return values

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> BevConfig:
        """Build from a plain dict; unknown keys are an error (typos must not pass silently)."""
        known = {f.name for f in fields(cls)}
        unknown = set(values) - known
        if unknown:
            raise ValueError(f"unknown BEV config keys: {sorted(unknown)}")
        return cls(**values)


_CHANNEL_OPTION_DEFAULTS = {f.name: f.default for f in fields(BevConfig) if f.name in CHANNEL_OPTIONS}

PRESETS: dict[str, dict[str, Any]] = {
    # The paper's raster.
    "paper": {},
    # Same 102.4 m field of view at 0.8 m/px: 16x fewer pixels, for fast CPU training and inference.
    "fast": {"height_px": 128, "width_px": 128, "resolution_m": 0.8, "ego_row": 90, "ego_col": 64,
             "goal_block_px": 2},
    # The same two with the 'speed_limits' channel (for a checkpoint trained with it; fast_limits: the shipped one's).
    "paper_limits": {"speed_limit_channel": True},
    "fast_limits": {"height_px": 128, "width_px": 128, "resolution_m": 0.8, "ego_row": 90, "ego_col": 64,
                    "goal_block_px": 2, "speed_limit_channel": True},
}


def bev_preset(name: str, **overrides: Any) -> BevConfig:
    """A named configuration (``paper``, ``fast``, ``paper_limits``, ``fast_limits``) with optional overrides."""
    if name not in PRESETS:
        raise ValueError(f"unknown BEV preset '{name}', choose one of {sorted(PRESETS)}")
    return BevConfig.from_dict({**PRESETS[name], **overrides})
