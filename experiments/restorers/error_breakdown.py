"""What the shipped dlkpn_t's remaining error is: oracles on 32 held-out scenes (188x621).

Each oracle repairs one part of the output and reports the PSNR: the per-image, per-channel mean
error (a global brightness offset), the streak pixels (RCFLane's matte R >= 0.1), or fog and
darkening (RCFLane's own ``o1``: the rain with every streak, no fog, no darkening). Then the
correlation of the per-image brightness error with each scene's camera exposure. Run from the
repository root: ``python experiments/restorers/error_breakdown.py [COUNT]`` (default 32; 8
gives the README's 8-scene set, whose rain draw is the one ``eval_restorer.py`` uses).
"""

import sys

import torch

import kpn
from depth.data import LaneScenes
from depth.data.scenes import sample_scene, stack_scenes
from kpn.evaluation.protocol import (
    HELD_OUT_SEED_OFFSET,
    held_out_rain,
    held_out_scenes,
    streak_mask,
)
from kpn.metrics import psnr

SIZE, SEED = (188, 621), 0


def oracles(clean: torch.Tensor, layers: dict, restored: torch.Tensor) -> dict:
    """The restored images and each oracle's repair of them, by row name."""
    streaks = streak_mask(layers["rain"]).expand_as(clean)
    elsewhere = (~streaks).float()
    error = restored - clean
    bias = (error * elsewhere).sum((2, 3), keepdim=True) / elsewhere.sum((2, 3), keepdim=True)
    return {
        "dlkpn_t": restored,
        "oracle: per-image, per-channel offset removed": restored - bias,
        "oracle: streak pixels from the truth": torch.where(streaks, clean, restored),
        "oracle: both of the above": torch.where(streaks, clean, restored - bias),
        "oracle: fog and darkening undone exactly (RCFLane's o1)": layers["o1"].clamp(0, 1),
        "bias": bias,
    }


def main(count: int = 32) -> None:
    """Print the oracle PSNRs and the brightness error's correlation with exposure."""
    clean = held_out_scenes(LaneScenes, count, SIZE, SEED, "cpu")[0]
    layers = held_out_rain(clean, "rainkitti", return_layers=True)
    model = kpn.create_model("dlkpn_t", pretrained=True)
    with torch.no_grad():
        restored = torch.cat([model(layers["output"][i : i + 4]) for i in range(0, count, 4)])
    rows = oracles(clean, layers, restored)
    bias = rows.pop("bias")
    for name, image in rows.items():
        print(f"{name}: {float(psnr(image, clean)):.2f} dB")
    scenes = [sample_scene(SEED + HELD_OUT_SEED_OFFSET, i) for i in range(count)]
    exposure = stack_scenes(scenes, "cpu")["exposure"]
    brightness_error = bias.mean((1, 2, 3))
    print(f"mean |per-image brightness error|: {float(brightness_error.abs().mean()):.3f}")
    r = torch.corrcoef(torch.stack([exposure, brightness_error]))[0, 1]
    print(f"correlation with the scene's camera exposure: {float(r):.2f}")


if __name__ == "__main__":
    main(*map(int, sys.argv[1:2]))
