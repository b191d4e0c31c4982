"""The noise rain adds to a self-supervised photometric loss: one field of drops vs fresh draws.

LaneScenes clips at KITTI's size, driving at 36 km/h, 10 Hz: frame 0 warped onto frame 1 with
the true depth and motion (what Monodepth2-style losses compare), mean absolute residual in
grey levels over the pixels both frames see. Clean | rain as one field of drops
(`PhysicalRainAug.sequence`) | rain drawn afresh for every frame; 25 mm/h, a wet road.

    python experiments/rainaug/reprojection_probe.py [--scenes 8]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "depth"))
from test_scene_sequences import warp_back  # the warp the geometry test checks

from depth.data import LaneScenes
from rainaug import PhysicalRainAug


def residual(clip, depth, position) -> float:
    seen, inside, _ = warp_back(clip[:, 0], depth[:, 1], position[:, 1], clip.shape[-2:])
    valid = inside & (depth[:, 1, 0] > 0)
    return float((seen - clip[:, 1]).abs().mean(1)[valid].mean() * 255)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", type=int, default=8)
    args = parser.parse_args()
    scenes = LaneScenes(args.scenes, size=(375, 1242), seed=5)
    clip, depth, position = scenes.sequence(range(args.scenes), frames=2, speed_kmh=36.0)
    dense = torch.where(depth > 0, depth, torch.inf)
    aug = PhysicalRainAug(rain_rate=25.0, speed_kmh=36.0, wetness=1.0, puddles=0.2)
    torch.manual_seed(0)
    one_field = aug.sequence(clip, depth=dense, interval=0.1)
    fresh = torch.stack([aug(clip[:, k], depth=dense[:, k]) for k in range(2)], 1)
    renders = {"clean": clip, "one field": one_field, "fresh draws": fresh}
    results = {name: residual(x, depth, position) for name, x in renders.items()}
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
