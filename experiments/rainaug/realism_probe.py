"""What physical rain does to a frame, in the numbers a driving engineer would look at.

On LaneScenes at KITTI's full size, per rain rate: the streaks' own change (mean absolute
difference in 8-bit grey levels between the render and the same render without streaks),
the streaks visible one by one (connected blobs of >= 6 px changed by >= 3 DN), the share of
pixels changed by > 3 DN, and how much the sky moves (clean vs rainy, sky pixels), by day and
on the same scenes darkened to night (x 0.08).

    python experiments/rainaug/realism_probe.py [--scenes 8] [--rates 1 10 25 100]
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch
from scipy import ndimage

from depth.data import LaneScenes
from rainaug.physics import physical_rain, sample_physical


def measure(img, depth, rate, seed, **kwargs):
    params = sample_physical(
        img.shape[0], rain_rate=float(rate), wind=0.0, generator=torch.Generator().manual_seed(seed)
    )
    layers = physical_rain(img, depth, params, return_layers=True, **kwargs)
    out, veil = (layers["output"] * 255).round(), (layers["attenuated"] * 255).round()
    diff = (out - veil).abs().mean(1)  # the streaks' own change, grey levels
    blobs = 0
    for d in diff.numpy():
        labels, _n = ndimage.label(d >= 3)
        sizes = np.bincount(labels.ravel())[1:]
        blobs += int((sizes >= 6).sum())
    sky = torch.isinf(depth).expand_as(img)
    sky_change = (out - img * 255).abs()[sky].mean() if sky.any() else torch.tensor(0.0)
    return {
        "streak_mad_dn": float(diff.mean()),
        "visible_streaks_per_frame": blobs / img.shape[0],
        "pixels_over_3dn_pct": float((diff > 3).float().mean() * 100),
        "sky_change_dn": float(sky_change),
        "psnr_db": float(10 * torch.log10(255**2 / ((out - img * 255) ** 2).mean())),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", type=int, default=8)
    parser.add_argument("--rates", type=float, nargs="+", default=[1, 10, 25, 100])
    args = parser.parse_args()
    img, depth = LaneScenes(args.scenes, size=(375, 1242), seed=3).batch(range(args.scenes))
    depth = torch.where(depth > 0, depth, torch.inf)  # sky and far ground: far away
    results = {}
    for light, scale in (("day", 1.0), ("night", 0.08)):
        for rate in args.rates:
            r = measure(img * scale, depth, rate, seed=int(rate))
            results[f"{light}_{rate:g}"] = r
            print(light, f"{rate:g} mm/h", {k: round(v, 3) for k, v in r.items()})
    print(json.dumps(results))


if __name__ == "__main__":
    main()
