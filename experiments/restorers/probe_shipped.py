"""Four probes of the shipped dlkpn_t behind README figures the tables do not give.

1. Layer 2's worth: 8 held-out 188x621 scenes (``rainkitti``), ``mode="single"`` against full
   (and full without the gate).
2. The restorer without its gate on other generators' rain (photo gains, ``gate=False``).
3. The gate's probability on clean held-out scenes at three sizes.
4. What each part costs at 1238x374 (best of 8): kpn_t, dlkpn_t's layer 1 and gate, and its plain
   and lean layer 2 (``DLKPN(lean=True)``, untrained: the time does not depend on the weights).

Usage: python experiments/restorers/probe_shipped.py   (about 1 min on the 2-core CPU)
"""

import sys
from pathlib import Path

import torch

import kpn
from depth.data import LaneScenes
from kpn.evaluation.protocol import held_out_rain, held_out_scenes, quality, streak_mask
from kpn.evaluation.timing import best_ms
from kpn.metrics import psnr


def layer2_worth(model) -> None:
    """Held-out PSNR with layer 1 alone and with both layers."""
    clean = held_out_scenes(LaneScenes, 8, (188, 621), 0, "cpu")[0]
    layers = held_out_rain(clean, "rainkitti", return_layers=True)
    rainy, streaks = layers["output"], streak_mask(layers["rain"])
    for mode in ("single", "full"):
        model.mode = mode
        scores = quality(model, rainy, clean, streaks=streaks)
        print(
            f"8 scenes, mode {mode}: PSNR {scores['psnr']:.2f}, on streaks "
            f"{scores['psnr_streaks']:.2f}"
        )
    model.mode = "full"
    ungated = kpn.create_model("dlkpn_t", pretrained=True, gate=False).eval()
    print(f"8 scenes, full, no gate: PSNR {quality(ungated, rainy, clean)['psnr']:.2f}")


def ungated_photo_gains() -> None:
    """Mean photo gain of the shipped restorer without its gate, per rain generator."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))
    from eval_real_photos import RAIN_SEED, render_rain, skimage_photos

    ungated = kpn.create_model("dlkpn_t", pretrained=True, gate=False).eval()
    for generator in ("rcflane", "kornia", "albumentations"):
        gains = []
        for clean in skimage_photos().values():
            rainy = render_rain(clean, generator, "rainkitti", RAIN_SEED)
            gains.append(float(psnr(ungated(rainy), clean) - psnr(rainy, clean)))
        print(f"photos, {generator}, no gate: mean gain {sum(gains) / len(gains):+.2f} dB")


def gate_on_clean_scenes(model) -> None:
    """The gate's probability range on four clean held-out scenes per size."""
    for size in ((96, 160), (96, 320), (188, 621)):
        clean = LaneScenes(4, size, 1000).batch(range(4))[0]
        p = torch.sigmoid(model.gate(clean))
        print(f"gate p on clean {size[0]}x{size[1]} scenes: {p.min():.3f}-{p.max():.3f}")


def part_costs(model) -> None:
    """Milliseconds of each part on one 1238x374 image (padded to 384x1248, as inside DLKPN)."""
    x = torch.rand(1, 3, 384, 1248)
    guide = torch.cat([x, x], dim=1)
    lean = kpn.create_model("dlkpn_t", lean=True).eval()
    parts = {
        "kpn_t": kpn.create_model("kpn_t", pretrained=True).eval(),
        "dlkpn_t layer 1": model.layer1,
        "dlkpn_t gate": model.gate,
        "plain layer 2": lambda x: model.layer2(guide, x),
        "lean layer 2": lambda x: lean.layer2(guide, x),
    }
    for name, part in parts.items():
        print(f"{name}: {best_ms(lambda part=part: part(x), repeats=8):.1f} ms")


@torch.no_grad()
def main() -> None:
    """Run the four probes on the shipped dlkpn_t."""
    model = kpn.create_model("dlkpn_t", pretrained=True).eval()
    layer2_worth(model)
    ungated_photo_gains()
    gate_on_clean_scenes(model)
    part_costs(model)


if __name__ == "__main__":
    main()
