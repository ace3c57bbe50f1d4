"""vtt: the project's small ROS-free tools (ROS nodes have their own entry points).

vtt render --out DIR --preset paper|fast: rasterize the built-in intersection example to PNG + JSON."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from vtt_ros.cli_format import HelpFormatter

if TYPE_CHECKING:
    import numpy as np

PRESETS = ("paper", "fast", "paper_limits", "fast_limits")  # vtt_ros.bev.config.PRESETS (--help stays fast)


def example_raster(preset_name: str) -> tuple[np.ndarray, np.ndarray]:
    """Rasterize the built-in intersection example; returns (raster [C, H, W], states [S])."""
    from vtt_ros import examples
    from vtt_ros.bev import BevInputs, BevRasterizer, bev_preset, state_vector
    from vtt_ros.units import NS_PER_S

    cfg = bev_preset(preset_name)
    inputs = BevInputs(cfg)
    inputs.update_map(examples.intersection_map())
    inputs.update_route(examples.left_turn_route())
    now_ns = 10 * NS_PER_S
    for k in range(21):  # 2 s of perception at 10 Hz
        stamp = now_ns - 2 * NS_PER_S + k * NS_PER_S // 10
        inputs.update_objects(examples.traffic(stamp, (stamp - now_ns) / NS_PER_S))
    inputs.update_lights(examples.lights(now_ns))
    inputs.update_ego(examples.ego_approaching(now_ns))
    scene, reason = inputs.scene(now_ns)
    if scene is None:
        raise RuntimeError(reason)
    raster = BevRasterizer(cfg).rasterize(scene)
    return raster, state_vector(scene.ego, scene.lane_map, scene.lights, cfg)


def write_channels_png(raster: np.ndarray, preset_name: str, path: Path) -> None:
    """Composite RGB next to a grid of the individual channels."""
    import cv2
    import numpy as np

    from vtt_ros.bev import bev_preset
    from vtt_ros.bev.render import render_rgb

    cfg = bev_preset(preset_name)
    rgb = render_rgb(raster, cfg)
    tiles = [cv2.putText(np.dstack([c] * 3).copy(), name, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                         (0, 255, 255), 1) for c, name in zip(raster, cfg.channel_names, strict=True)]
    while len(tiles) % 4:
        tiles.append(np.zeros_like(tiles[0]))
    grid = np.vstack([np.hstack(tiles[i:i + 4]) for i in range(0, len(tiles), 4)])
    scale = grid.shape[1] / rgb.shape[1]
    big = cv2.resize(rgb, (grid.shape[1], int(rgb.shape[0] * scale)), interpolation=cv2.INTER_NEAREST)
    cv2.imwrite(str(path), cv2.cvtColor(np.vstack([big, grid]), cv2.COLOR_RGB2BGR))


def cmd_render(args: argparse.Namespace) -> int:
    from vtt_ros.bev import bev_preset
    from vtt_ros.bev.states import STATE_NAMES

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    raster, states = example_raster(args.preset)
    elapsed_ms = (time.perf_counter() - t0) * 1e3
    png = out / f"bev_example_{args.preset}.png"
    write_channels_png(raster, args.preset, png)
    summary = {"preset": args.preset, "shape": list(raster.shape), "channels": bev_preset(args.preset).channel_names,
               "states": dict(zip(STATE_NAMES, map(float, states), strict=True)), "png": str(png),
               "build_and_rasterize_ms": round(elapsed_ms, 2)}
    (out / f"bev_example_{args.preset}.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {png} ({raster.shape[0]} channels, {raster.shape[1]}x{raster.shape[2]} px)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vtt", description=__doc__, formatter_class=HelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    render = sub.add_parser("render", help="rasterize the built-in example scene to PNG + JSON",
                            description="Rasterize the built-in intersection example: a PNG (composite + every "
                                        "channel) and a JSON summary (shape, channels, dynamic states, timing).",
                            formatter_class=HelpFormatter)
    render.add_argument("--out", default="out", help="output folder (created)")
    render.add_argument("--preset", default="paper", choices=PRESETS,
                        help="BEV geometry: paper (512 x 512 at 0.2 m) or fast (128 x 128 at 0.8 m)")
    render.set_defaults(func=cmd_render)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (OSError, ValueError, RuntimeError) as err:
        print(f"vtt {args.command}: error: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
