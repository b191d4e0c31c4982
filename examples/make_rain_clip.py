"""The animated clip on the Physical rain page: one field of drops, water on the glass, 10 Hz.

    python examples/make_rain_clip.py --out docs/img

A lane scene driven through at 36 km/h, ten frames at KITTI's 10 Hz (real time, looping), 25
mm/h on a wet road with water on the glass (`RainyConditions.sequence`): the streaks are one
field of drops falling from frame to frame, the drops on the glass stay, slide, grow and
merge, and a wiper sweeps them off at 0.6 s. A 600x260 px crop at 1:1.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import torch
from PIL import Image

from depth.data import LaneScenes
from rainaug import RainyConditions

CROP = (slice(100, 360), slice(330, 930))  # rows, columns: the road ahead and its sides
FRAMES, INTERVAL = 10, 0.1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("docs/img"))
    args = parser.parse_args()
    scenes = LaneScenes(2, size=(375, 1242), max_depth=1e4)
    clip, depth, _ = scenes.sequence([1], frames=FRAMES, speed_kmh=36.0, interval=INTERVAL)
    depth = torch.where(depth > 0, depth, math.inf)
    torch.manual_seed(3)
    rain = RainyConditions(rain_rate=25.0, light="day", wet=True, lens=True, speed_kmh=36.0)
    rainy = rain.sequence(clip, depth=depth, interval=INTERVAL, wiper_period=0.6)
    frames = [
        Image.fromarray((frame[(slice(None), *CROP)] * 255).round().byte().permute(1, 2, 0).numpy())
        for frame in rainy[0]
    ]
    args.out.mkdir(parents=True, exist_ok=True)
    frames[0].save(args.out / "physical_clip.gif", save_all=True, append_images=frames[1:],
                   duration=int(INTERVAL * 1000), loop=0)  # fmt: skip


if __name__ == "__main__":
    main()
