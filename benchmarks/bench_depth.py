"""Depth training cost vs data cost: is generating and raining a batch ever the bottleneck?

    python benchmarks/bench_depth.py [--device cuda] [--size 352x704] [--batch 4] [--repeats 3]

From one run: ms per training step (forward + backward + AdamW) of lapdepth_r18 and
lapdepth_r50, ms to render the same batch of LaneScenes, and ms of RCFLaneAug (rainkitti) on it.
Target: render + rain <= 20% of a lapdepth_r18 step on the same device.
"""

from __future__ import annotations

import argparse

import torch
from benchmarks_common import best_ms, depth_training_step

from depth import create_model
from depth.data import LaneScenes
from kpn.engine import parse_size
from rainaug import RCFLaneAug


def training_step(name: str, images, depths, device: str):
    model = create_model(name).to(device).train()
    return depth_training_step(
        model, torch.optim.AdamW(model.parameters(), lr=1e-4), images, depths
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--size", default="352x704")
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    height, width = parse_size(args.size)
    scenes = LaneScenes(1000, size=(height, width))
    indices = list(range(args.batch))
    images, depths = scenes.batch(indices, args.device)
    rain = RCFLaneAug.from_preset("rainkitti").to(args.device)
    rows = {
        "render LaneScenes batch": best_ms(
            lambda: scenes.batch(indices, args.device), args.repeats, args.device
        ),
        "RCFLaneAug on it": best_ms(lambda: rain(images), args.repeats, args.device),
    }
    for name in ("lapdepth_r18", "lapdepth_r50"):
        rows[f"{name} train step"] = best_ms(
            training_step(name, images, depths, args.device), args.repeats, args.device
        )
    data = rows["render LaneScenes batch"] + rows["RCFLaneAug on it"]
    step = rows["lapdepth_r18 train step"]
    print(
        f"device={args.device} threads={torch.get_num_threads()} "
        f"batch={args.batch} {height}x{width}"
    )
    for name, ms in rows.items():
        print(f"{name:<28}{ms:>10.1f} ms")
    print(f"{'render + rain / r18 step':<28}{100 * data / step:>10.1f} %  (target <= 20 %)")


if __name__ == "__main__":
    main()
