"""Model and loss configuration (plain dataclasses, dict round-trip, unknown keys rejected).

``ModelConfig`` holds everything a model and its losses need: the BEV geometry (``bev``: the
:class:`vtt_ros.bev.config.BevConfig` the model reads, the one definition of raster size, resolution, ego pixel,
vehicle and channel layout), the network sizes, the value-iteration settings, the low-level bounds and the loss
weights (``LossWeights``). Presets:

- ``default``: small and fast on 2 CPU cores, for the ``fast`` 128 x 128 @ 0.8 m BEV (``vtt_ros.bev.config``).
- ``paper``: paper-size transformer for the 512 x 512 @ 0.2 m BEV.
- ``tiny``: the ``default`` geometry with minimal widths, for unit tests.

Derived grids (all share the BEV's field of view, see :class:`vtt_ros.model.grid.GridGeometry`):

- token grid: BEV / ``patch_px``;
- value-iteration (VI) grid: token grid x ``reward_upsample`` (cell = ``patch_px / reward_upsample`` px);
- cost-map grid: VI grid x ``cost_upsample``;
- auxiliary-loss raster: BEV / ``aux_raster_stride``.

Inputs: a model records the names of what it reads, ``state_names`` (of :data:`vtt_ros.bev.states.STATE_NAMES`,
in that order) and the BEV's ``channel_names`` (from ``bev``); ``input_names`` lists both. A dict without
``state_names`` (every checkpoint written before they existed, e.g. the one shipped before the speed limits) reads
the legacy 7 states.

Older dicts (checkpoints, ONNX metadata, ``model_overrides`` written before ``bev`` existed) carry the geometry as
flat fields (``bev_height_px``, ``resolution_m``, ``goal_channel``, ...): ``ModelConfig.from_dict`` converts them
(:func:`upgrade_flat_geometry`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from vtt_ros.bev.config import PRESETS as BEV_PRESETS
from vtt_ros.bev.config import BevConfig, bev_preset
from vtt_ros.bev.states import LEGACY_STATE_NAMES, STATE_NAMES, STATE_SCALES
from vtt_ros.model.grid import GridGeometry

MODEL_KINDS = ("vtt", "vtn", "p2t", "bc")
# old field name -> new (one name per quantity across the project); older checkpoints and ONNX metadata use the old
RENAMED_FIELDS = {"accel_max_mps2": "max_accel_mps2", "curvature_max_1pm": "max_curvature_1pm"}
DEFAULT_BEV_PRESET = "fast"  # the BEV of ModelConfig() and of the 'default' / 'tiny' presets
# Flat geometry fields of model config dicts written before ModelConfig held a BevConfig -> BevConfig field
FLAT_GEOMETRY = {"bev_height_px": "height_px", "bev_width_px": "width_px", "resolution_m": "resolution_m",
                 "ego_row": "ego_row", "ego_col": "ego_col"}
FLAT_VEHICLE = {"vehicle_length_m": "length_m", "vehicle_width_m": "width_m", "rear_overhang_m": "rear_overhang_m"}
# ... and the flat fields that the BEV's channel layout determines (checked against it, then dropped)
FLAT_CHANNELS = {"in_channels": None, "goal_channel": "goal", "drivable_channel": "drivable_area",
                 "obstacle_channel": "obstacles_t-0.0s"}


@dataclass
class LossWeights:
    """Weights of the loss terms (0 disables a term) and the focal-loss shape.

    total = policy_nll * L_nll + state_l1 * L_states + control_l2 * L_controls + control_reg * L_reg
            + cost_focal * L_focal + offroad * L_offroad + collision * L_collision
    """

    policy_nll: float = 1.0  # NLL of the expert's grid actions under pi^k (MaxEnt IRL)
    state_l1: float = 1.0  # L1 on (x_m, y_m, yaw_rad, v_mps), summed over the 4 components
    control_l2: float = 1.0  # L2 on (accel, curvature) vs the expert's, each divided by its bound
    control_reg: float = 0.0  # paper eq. 8 regulariser: L2 of the predicted controls themselves (divided by bounds)
    cost_focal: float = 1.0  # pixel focal loss of the cost maps vs the expert's future footprint
    offroad: float = 0.5  # Gaussian footprint mass outside the drivable area
    collision: float = 0.5  # Gaussian footprint mass on (future) obstacle occupancy
    state_weights: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)  # per-component L1 weights x, y, yaw, v
    focal_alpha: float = 0.25
    focal_gamma: float = 2.0

    def __post_init__(self) -> None:
        self.state_weights = tuple(float(w) for w in self.state_weights)
        if len(self.state_weights) != 4:
            raise ValueError("state_weights needs 4 values (x, y, yaw, v)")
        negative = [f.name for f in fields(self) if f.name != "state_weights" and getattr(self, f.name) < 0]
        if negative:
            raise ValueError(f"loss weights must be >= 0: {negative}")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON / YAML types (tuples become lists)."""
        return _plain(asdict(self))

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> LossWeights:
        _reject_unknown(cls, values, "loss")
        return cls(**values)


@dataclass
class ModelConfig:
    """Model kind, input geometry (``bev``), network sizes, VI settings, low-level bounds and loss weights.

    The geometry read-outs (``bev_height_px``, ``resolution_m``, ``goal_channel``, ``vehicle_length_m``, ...) are
    properties of ``bev``, not fields of their own.
    """

    kind: str = "vtt"  # vtt | vtn (CNN encoder) | p2t (CNN reward + GRU head) | bc (encoder -> waypoints)
    # --- input: the raster the model reads (geometry, vehicle, channel layout) and the state vector ---
    bev: BevConfig = field(default_factory=lambda: bev_preset(DEFAULT_BEV_PRESET))
    state_names: tuple[str, ...] = LEGACY_STATE_NAMES  # the dynamic states read, a sub-sequence of STATE_NAMES
    state_dim: int | None = None  # None: len(state_names)
    state_scale: tuple[float, ...] | None = None  # states are divided by this; None: STATE_SCALES of the names
    # --- encoder ---
    patch_px: int = 8  # total stride of the conv patch stem (power of 2)
    embed_dim: int = 64
    depth: int = 2  # transformer layers (or CNN residual blocks at token resolution)
    num_heads: int = 4
    mlp_ratio: float = 2.0
    dropout: float = 0.0
    # --- high level: reward, soft value iteration, cost-map decoder ---
    reward_upsample: int = 2
    vi_horizon: int = 24  # K value-iteration / SVF steps
    goal_miss_value: float = -50.0  # terminal value V^K outside the goal mask (0 inside)
    obstacle_penalty: float = 2.0  # reward -= penalty * obstacle fraction of the cell
    decoder_channels: int = 32
    cost_upsample: int = 2
    # --- low level ---
    num_waypoints: int = 12
    dt_s: float = 0.5
    rnn_hidden: int = 64
    max_accel_mps2: float = 4.0
    max_curvature_1pm: float = 0.2
    # --- losses ---
    aux_raster_stride: int = 2  # default 64x64 @ 1.6 m for the fast BEV
    footprint_sigma_scale: float = 0.5  # Gaussian sigma = scale * half length / half width
    loss: LossWeights = field(default_factory=LossWeights)

    def __post_init__(self) -> None:
        # an own copy: presets and callers keep theirs (BevConfig is mutable)
        self.bev = BevConfig.from_dict(self.bev if isinstance(self.bev, dict) else self.bev.to_dict())
        if isinstance(self.loss, dict):
            self.loss = LossWeights.from_dict(self.loss)
        self.state_names = tuple(str(n) for n in self.state_names)
        known = [n for n in self.state_names if n in STATE_SCALES]
        if self.state_dim is None:
            self.state_dim = len(self.state_names)
        if self.state_scale is None:
            self.state_scale = tuple(STATE_SCALES[n] for n in known)
        self.state_scale = tuple(float(s) for s in self.state_scale)
        self.validate()

    def validate(self) -> None:
        """Raise ValueError listing every inconsistency."""
        problems = []
        if self.kind not in MODEL_KINDS:
            problems.append(f"unknown model kind '{self.kind}', choose one of {list(MODEL_KINDS)}")
        p = self.patch_px
        if p < 2 or p & (p - 1):
            problems.append(f"patch_px {p} must be a power of 2 >= 2")
        elif self.bev_height_px % p or self.bev_width_px % p:
            problems.append(f"BEV {self.bev_height_px}x{self.bev_width_px} not divisible by patch_px {p}")
        elif p % self.reward_upsample:
            problems.append(f"patch_px {p} not divisible by reward_upsample {self.reward_upsample}")
        for name in ("reward_upsample", "cost_upsample", "aux_raster_stride", "vi_horizon", "num_waypoints",
                     "embed_dim", "depth", "num_heads", "decoder_channels", "rnn_hidden"):
            if getattr(self, name) < 1:
                problems.append(f"{name} must be >= 1")
        if self.embed_dim % self.num_heads:
            problems.append(f"embed_dim {self.embed_dim} not divisible by num_heads {self.num_heads}")
        if self.bev_height_px % self.aux_raster_stride or self.bev_width_px % self.aux_raster_stride:
            problems.append("BEV size not divisible by aux_raster_stride")
        if len(self.state_scale) != self.state_dim or min(self.state_scale, default=0.0) <= 0:
            problems.append(f"state_scale needs {self.state_dim} positive values")
        order = [n for n in STATE_NAMES if n in self.state_names]
        if list(self.state_names) != order or len(set(self.state_names)) != len(self.state_names):
            problems.append(f"state_names {list(self.state_names)} must be distinct names of {list(STATE_NAMES)}, "
                            "in that order")
        if self.state_dim != len(self.state_names):
            problems.append(f"state_dim {self.state_dim} != {len(self.state_names)} state_names")
        if self.goal_miss_value > 0 or self.obstacle_penalty < 0:
            problems.append("goal_miss_value must be <= 0 and obstacle_penalty >= 0")
        if self.dt_s <= 0 or self.max_accel_mps2 <= 0 or self.max_curvature_1pm <= 0:
            problems.append("dt_s, max_accel_mps2 and max_curvature_1pm must be > 0")
        if problems:
            raise ValueError("invalid model config: " + "; ".join(problems))

    @property
    def input_names(self) -> dict[str, list[str]]:
        """What the model reads, by name: ``{"states": [...], "channels": [...]}`` (the checkpoint's input set)."""
        return {"states": list(self.state_names), "channels": list(self.bev.channel_names)}

    # --- geometry read-outs of ``bev`` ---
    @property
    def bev_height_px(self) -> int:
        return self.bev.height_px

    @property
    def bev_width_px(self) -> int:
        return self.bev.width_px

    @property
    def resolution_m(self) -> float:
        return self.bev.resolution_m

    @property
    def ego_row(self) -> int:
        return self.bev.ego_row

    @property
    def ego_col(self) -> int:
        return self.bev.ego_col

    @property
    def in_channels(self) -> int:
        return self.bev.num_channels

    @property
    def goal_channel(self) -> int:
        return self.bev.channel_index("goal")

    @property
    def drivable_channel(self) -> int:
        return self.bev.channel_index("drivable_area")

    @property
    def obstacle_channel(self) -> int:
        """Obstacles at t-0.0 s (VI obstacle penalty, static collision fallback)."""
        return self.bev.channel_index("obstacles_t-0.0s")

    @property
    def vehicle_length_m(self) -> float:
        return self.bev.vehicle.length_m

    @property
    def vehicle_width_m(self) -> float:
        return self.bev.vehicle.width_m

    @property
    def rear_overhang_m(self) -> float:
        return self.bev.vehicle.rear_overhang_m

    # --- derived grids ---
    def _grid(self, stride_px: int) -> GridGeometry:
        return GridGeometry(height=self.bev_height_px // stride_px, width=self.bev_width_px // stride_px,
                            stride_px=stride_px, resolution_m=self.resolution_m,
                            ego_row=self.ego_row, ego_col=self.ego_col)

    @property
    def token_grid(self) -> GridGeometry:
        return self._grid(self.patch_px)

    @property
    def vi_grid(self) -> GridGeometry:
        """Grid of the reward map, value iteration, SVF and policy."""
        return self._grid(self.patch_px // self.reward_upsample)

    @property
    def cost_grid(self) -> GridGeometry:
        """Grid of the temporal cost maps (and of the focal-loss targets). Its stride may be fractional."""
        return GridGeometry(height=self.vi_grid.height * self.cost_upsample,
                            width=self.vi_grid.width * self.cost_upsample,
                            stride_px=self.vi_grid.stride_px / self.cost_upsample, resolution_m=self.resolution_m,
                            ego_row=self.ego_row, ego_col=self.ego_col)

    @property
    def aux_grid(self) -> GridGeometry:
        """Raster of the off-road / collision auxiliary losses."""
        return self._grid(self.aux_raster_stride)

    # --- dict round-trip ---
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON / YAML types (tuples become lists, ``bev`` and ``loss`` nested dicts; ``bev`` as
        ``BevConfig.to_dict`` writes it)."""
        return {**_plain(asdict(self)), "bev": self.bev.to_dict()}

    @classmethod
    def from_dict(cls, values: dict[str, Any], bev: BevConfig | None = None) -> ModelConfig:
        """Build from a plain dict (e.g. YAML); unknown keys (also inside ``loss``) are an error.

        Flat geometry fields of older dicts are converted (:func:`upgrade_flat_geometry`; ``bev``: the BEV the
        dict was written with, e.g. a checkpoint's ``bev_config``).
        """
        values = {RENAMED_FIELDS.get(k, k): v for k, v in upgrade_flat_geometry(values, bev).items()}
        _reject_unknown(cls, values, "model")
        return cls(**values)

    @classmethod
    def from_bev_config(cls, bev: BevConfig, preset_name: str = "default", **overrides: Any) -> ModelConfig:
        """A preset on the BEV ``bev`` (its geometry, vehicle and channel layout)."""
        return preset(preset_name, **{"bev": bev, **overrides})

    def with_kind(self, kind: str) -> ModelConfig:
        """A copy with another model kind (validated)."""
        return replace(self, kind=kind)


def upgrade_flat_geometry(values: dict[str, Any], bev: BevConfig | None = None) -> dict[str, Any]:
    """``values`` with the flat geometry fields of an older model config dict folded into its ``bev``.

    The BEV they refine: ``values["bev"]``, else ``bev``, else the BEV preset whose raster matches the flat
    fields (``fast`` when none does: the old ``ModelConfig`` default). Flat raster / vehicle fields set it
    (as overrides always did); the channel fields must agree with its channel layout (ValueError otherwise).
    Dicts without flat fields come back unchanged.
    """
    flat = set(values) & (set(FLAT_GEOMETRY) | set(FLAT_VEHICLE) | set(FLAT_CHANNELS))
    if not flat:
        return values
    out = {k: v for k, v in values.items() if k not in flat}
    base = out.get("bev", bev)
    if base is None:
        base = bev_preset(_matching_bev_preset({FLAT_GEOMETRY[k]: values[k] for k in flat & set(FLAT_GEOMETRY)}))
    elif isinstance(base, dict):
        base = BevConfig.from_dict(base)
    geometry = {FLAT_GEOMETRY[k]: values[k] for k in flat & set(FLAT_GEOMETRY)}
    vehicle = {FLAT_VEHICLE[k]: values[k] for k in flat & set(FLAT_VEHICLE)}
    upgraded = replace(base, **geometry, vehicle=replace(base.vehicle, **vehicle))
    for key in sorted(flat & set(FLAT_CHANNELS)):
        channel = FLAT_CHANNELS[key]
        expected = upgraded.num_channels if channel is None else \
            (upgraded.channel_index(channel) if channel in upgraded.channel_names else None)
        if values[key] != expected:
            raise ValueError(f"invalid model config: {key} {values[key]} does not match the BEV's channel layout "
                             f"({expected})")
    out["bev"] = upgraded
    return out


def _matching_bev_preset(geometry: dict[str, Any]) -> str:
    """The first BEV preset (``fast`` first) whose fields include ``geometry``, else ``fast``."""
    for name in (DEFAULT_BEV_PRESET, *BEV_PRESETS):
        candidate = bev_preset(name).to_dict()
        if all(candidate[k] == v for k, v in geometry.items()):
            return name
    return DEFAULT_BEV_PRESET


def _plain(values: dict[str, Any]) -> dict[str, Any]:
    return {k: _plain(v) if isinstance(v, dict) else list(v) if isinstance(v, tuple) else v
            for k, v in values.items()}


def _reject_unknown(cls: type, values: dict[str, Any], what: str) -> None:
    unknown = set(values) - {f.name for f in fields(cls)}
    if unknown:
        raise ValueError(f"unknown {what} config keys: {sorted(unknown)}")


PRESETS: dict[str, dict[str, Any]] = {
    # 128x128 @ 0.8 m BEV: 16x16 tokens, 32x32 VI grid (3.2 m cells), 64x64 cost maps (1.6 m).
    "default": {},
    # 512x512 @ 0.2 m BEV: 32x32 tokens of 256-d, 6 layers; 32x32 VI grid (3.2 m), 128x128 cost maps (0.8 m).
    "paper": {"bev": bev_preset("paper"), "patch_px": 16, "embed_dim": 256, "depth": 6, "num_heads": 8,
              "mlp_ratio": 4.0, "reward_upsample": 1, "decoder_channels": 64, "cost_upsample": 4, "rnn_hidden": 256,
              "aux_raster_stride": 4},
    # Unit tests: default geometry, minimal widths.
    "tiny": {"embed_dim": 32, "depth": 1, "num_heads": 2, "decoder_channels": 16, "rnn_hidden": 32},
}


def preset(name: str, **overrides: Any) -> ModelConfig:
    """A named configuration (``default``, ``paper`` or ``tiny``) with optional overrides (e.g. ``kind='vtn'``)."""
    if name not in PRESETS:
        raise ValueError(f"unknown model preset '{name}', choose one of {sorted(PRESETS)}")
    return ModelConfig.from_dict({**PRESETS[name], **overrides})
