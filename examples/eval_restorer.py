"""The paper's Table 1/3 columns (SSIM, PSNR, ms per 1238x374 image) for restorer checkpoints.

    python examples/eval_restorer.py runs/restorer/checkpoints/ckpt_00000400.pt [CKPT ...] \
        [--images 8] [--size 188x621] [--rain rainkitti] [--device cuda] [--adaptive]

Quality is measured on held-out LaneScenes (seed 1000 family) with fixed rain (seed 12345);
timing on one 1238x374 image on the chosen device.
"""

import argparse
from pathlib import Path

import torch

from depth.data import LaneScenes
from kpn.evaluation import format_table, load_restorer, ms_per_image, quality
from kpn.models import DLKPN
from kpn.train import HELD_OUT_RAIN_SEED, HELD_OUT_SEED_OFFSET
from rainaug import PRESETS
from rainaug.functional import rcflane, sample_params


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoints", nargs="+")
    parser.add_argument("--images", type=int, default=8)
    parser.add_argument("--size", default="188x621", help="HxW of the held-out scenes")
    parser.add_argument("--rain", default="rainkitti", choices=sorted(PRESETS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--adaptive", action="store_true", help="also DLKPN in adaptive mode")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    scenes = LaneScenes(args.images, size, args.seed + HELD_OUT_SEED_OFFSET)
    clean = scenes.batch(range(args.images), args.device)[0]
    params = sample_params(
        args.images,
        *size,
        PRESETS[args.rain],
        generator=torch.Generator().manual_seed(HELD_OUT_RAIN_SEED),
    )
    rainy = rcflane(clean, params)
    rows = [{"method": "rainy input"} | quality(None, rainy, clean)]
    for path in args.checkpoints:
        model = load_restorer(path, args.device)
        modes = ["full", "adaptive"] if isinstance(model, DLKPN) and args.adaptive else [None]
        for mode in modes:
            if mode is not None:
                model.mode = mode
            name = getattr(model, "registry_name", type(model).__name__) + (
                f" ({mode})" if mode else ""
            )
            row = {"method": f"{name} [{Path(path).name}]"} | quality(model, rainy, clean)
            rows.append(row | {"ms": ms_per_image(model, device=args.device)})
    print(format_table(rows))


if __name__ == "__main__":
    main()
