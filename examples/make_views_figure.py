"""The "Rain over time and across a rig" figure: a stereo pair and a frame strip, 1:1 crops.

    python examples/make_views_figure.py --out docs/img

One lane scene at KITTI's size and one draw of 50 mm/h. Top: the streak layer (x3) of the left
and right views of KITTI's rig (0.54 m): the same drops, each shifted by its own disparity.
Bottom: three frames 20 ms apart (a 50 Hz camera, so that a drop can be followed by eye; at
KITTI's 10 Hz a near drop falls ~65 cm between frames).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import torch
from labelled import label  # examples/labelled.py
from PIL import Image

from depth.data import LaneScenes
from rainaug.physics import Camera, physical_rain, sample_physical

CROP = (slice(120, 300), slice(200, 600))  # 400x180 px, 1:1
DARK = (40, 40, 40)  # the label's box on a black streak layer
BOUNDS = {"rain_rate": 50.0, "exposure": 0.002, "wind": 1.0, "speed_kmh": 0.0, "rig_width": 0.54}


def streaks(img, depth, params, view) -> torch.Tensor:
    layers = physical_rain(img, depth, params, Camera(), bounds=BOUNDS, view=view,
                           return_layers=True)  # fmt: skip
    return (3 * layers["streaks"][0]).clamp(0, 1).expand(3, -1, -1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("docs/img"))
    args = parser.parse_args()
    img, depth = LaneScenes(2, size=(375, 1242), max_depth=1e4).batch([1])
    depth = torch.where(depth > 0, depth, math.inf)
    params = sample_physical(
        1, rain_rate=50.0, wind=1.0, generator=torch.Generator().manual_seed(5)
    )
    pair = [({"offset": torch.tensor([[b, 0.0, 0.0]])}, name)
            for b, name in ((0.0, "left camera"), (0.54, "right camera, 0.54 m on"))]  # fmt: skip
    frames = [({"time": torch.tensor([t])}, f"t = {1000 * t:.0f} ms") for t in (0.0, 0.02, 0.04)]
    crops = [label(streaks(img, depth, params, v)[(slice(None), *CROP)], n, DARK) for v, n in pair]
    strip = [
        label(streaks(img, depth, params, v)[(slice(None), *CROP)], n, DARK) for v, n in frames
    ]
    w, h = crops[0].size
    small = [c.resize((w * 2 // 3, h * 2 // 3)) for c in strip]  # three across the page
    sheet = Image.new("RGB", (2 * w + 4, h + 4 + small[0].size[1]), "white")
    for i, crop in enumerate(crops):
        sheet.paste(crop, (i * (w + 4), 0))
    for i, crop in enumerate(small):
        sheet.paste(crop, (i * (small[0].size[0] + 2), h + 4))
    args.out.mkdir(parents=True, exist_ok=True)
    sheet.save(args.out / "physical_views.png")


if __name__ == "__main__":
    main()
