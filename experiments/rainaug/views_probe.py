"""Rain across a rig and over a clip: stereo consistency, flicker and cost, measured.

On LaneScenes at KITTI's size (a dry road, 25 mm/h, wind 1 m/s, static camera):

* stereo: of the streaks visible in the left view (drawn drops whose footprint peaks >= 2 %
  coverage, within 4 m), the share found in the right view at ``x - f B / Z`` of their own
  drop (the right streak layer >= 1 % there), B = 0.54 m; one field of drops vs independent
  draws per view;
* flicker: the mean frame-to-frame change of the streak layer on a static scene, 10 Hz:
  one field of drops vs independent draws vs one frozen draw;
* cost: a 10-frame clip through ``PhysicalRainAug.sequence`` vs 10 independent calls.

    python experiments/rainaug/views_probe.py [--scenes 2]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import torch

from depth.data import LaneScenes
from rainaug.physics import Camera, PhysicalRainAug, physical_rain, sample_drops, sample_physical

BASELINE, RATE = 0.54, 25.0
BOUNDS = {"rain_rate": RATE, "exposure": 0.002, "wind": 1.0, "speed_kmh": 0.0}


def stereo_share(img, depth, params, independent: bool) -> float:
    """Share of the left view's visible streaks the right view shows at f B / Z."""
    cam, (height, width) = Camera(), img.shape[-2:]
    bounds = BOUNDS | {"rig_width": BASELINE}
    right_params = replace(params, seed=params.seed + 99) if independent else params
    views = [({"offset": torch.zeros(1, 3)}, params),
             ({"offset": torch.tensor([[BASELINE, 0.0, 0.0]])}, right_params)]  # fmt: skip
    left, right = (
        physical_rain(img, depth, p, cam, bounds=bounds, view=v, return_layers=True)["streaks"]
        for v, p in views
    )
    found = total = 0
    for part in sample_drops(params, cam, height, width, bounds=bounds):
        x, y, z = (part[k][0] for k in ("x", "y", "z"))
        col, row = x.round().long(), y.round().long()
        inside = (
            (part["presence"][0] > 0) & (col >= 0) & (col < width) & (row >= 0) & (row < height)
        )
        inside &= z <= 4.0
        col, row, z = col[inside], row[inside], z[inside]
        visible = left[0, 0, row, col] >= 0.02
        target = (x[inside] - cam.focal * BASELINE / z).round().long()
        ok = visible & (target >= 0)
        found += int((right[0, 0, row[ok], target[ok]] >= 0.01).sum())
        total += int(ok.sum())
    return found / max(total, 1)


def flicker(img, depth, mode: str, frames: int = 4) -> float:
    aug = PhysicalRainAug(rain_rate=RATE, wind=1.0)
    torch.manual_seed(0)
    if mode == "volume":
        clip = img[:, None].expand(-1, frames, -1, -1, -1).contiguous()
        clip = aug.sequence(clip, depth=depth[:, None].expand(-1, frames, -1, -1, -1).contiguous())
    elif mode == "independent":
        clip = torch.stack([aug(img, depth=depth) for _ in range(frames)], 1)
    else:
        first = aug(img, depth=depth)
        clip = torch.stack([first] * frames, 1)
    return float((clip[:, 1:] - clip[:, :-1]).abs().mean() * 255)


def cost(img, depth, frames: int = 10) -> dict:
    aug = PhysicalRainAug(rain_rate=RATE)
    clip = img[:, None].expand(-1, frames, -1, -1, -1).contiguous()
    clip_depth = depth[:, None].expand(-1, frames, -1, -1, -1).contiguous()
    aug.sequence(clip, depth=clip_depth)
    start = time.perf_counter()
    aug.sequence(clip, depth=clip_depth)
    together = time.perf_counter() - start
    start = time.perf_counter()
    for _ in range(frames):
        aug(img, depth=depth)
    alone = time.perf_counter() - start
    return {
        "clip_ms_per_frame": 1e3 * together / frames,
        "single_ms_per_frame": 1e3 * alone / frames,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", type=int, default=2)
    args = parser.parse_args()
    img, depth = LaneScenes(args.scenes, size=(375, 1242), seed=3).batch(range(args.scenes))
    depth = torch.where(depth > 0, depth, torch.inf)
    results = {"stereo_volume": [], "stereo_independent": []}
    for i in range(args.scenes):
        params = sample_physical(
            1, rain_rate=RATE, wind=1.0, generator=torch.Generator().manual_seed(i)
        )
        for mode in ("volume", "independent"):
            share = stereo_share(img[i : i + 1], depth[i : i + 1], params, mode == "independent")
            results[f"stereo_{mode}"].append(share)
    results = {k: sum(v) / len(v) for k, v in results.items()}
    for mode in ("volume", "independent", "frozen"):
        results[f"flicker_{mode}_dn"] = flicker(img, depth, mode)
    results |= cost(img[:1], depth[:1])
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
