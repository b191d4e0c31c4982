"""How close can RCFLane get to the benchmarks' Photoshop rain? Fit it, compare what matches.

    python experiments/rainaug/fit_photoshop.py

Four procedural scenes at 96x320 rained by ``photoshop_light`` and ``photoshop_heavy`` (a fixed
draw), RCFLane fitted to each within the ``heavy`` preset's ranges (`rainaug.fit`); printed: the
PSNR of the fitted rendering's low-pass (Gaussian, 6 px) against the target's, and the streak
energy and orientation of each (`rainaug.fit.streak_statistics` of what the rain added).
"""

import torch

from depth.data import LaneScenes
from kpn.metrics import psnr
from rainaug.fit import _low_pass, fit_rcflane, streak_statistics
from rainaug.functional import rcflane
from rainaug.photoshop import photoshop_rain, sample_photoshop

clean, _ = LaneScenes(4, size=(96, 320)).batch(range(4))
for preset in ("photoshop_light", "photoshop_heavy"):
    generator = torch.Generator().manual_seed(1)
    target = photoshop_rain(clean, sample_photoshop(preset, 4, 96, 320, generator=generator))
    fitted = fit_rcflane(clean, target, preset="heavy", steps=150)
    render = rcflane(clean, fitted.params)
    low = float(psnr(_low_pass(render, 6.0).clamp(0, 1), _low_pass(target, 6.0).clamp(0, 1)))
    (e_fit, o_fit), (e_target, o_target) = (streak_statistics(x - clean) for x in (render, target))
    print(
        f"{preset}: low-pass PSNR {low:.1f} dB (rainy input vs clean: "
        f"{float(psnr(_low_pass(target, 6.0), _low_pass(clean, 6.0))):.1f} dB); streak energy "
        f"fitted {float(e_fit.mean()):.4f} vs target {float(e_target.mean()):.4f}; orientation "
        f"fitted {o_fit.mean(0).tolist()} vs target {o_target.mean(0).tolist()}"
    )
    print("  ranges:", {k: tuple(round(v, 3) for v in r) for k, r in fitted.ranges.items()})
