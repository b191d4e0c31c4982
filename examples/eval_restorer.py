"""The paper's Table 1/3 columns (SSIM, PSNR, ms per 1238x374 image) for restorer checkpoints.

    python examples/eval_restorer.py runs/restorer/checkpoints/ckpt_00000400.pt [CKPT ...] \
        [--images 8] [--size 188x621] [--rain rainkitti] [--device cuda] [--adaptive]
    python examples/eval_restorer.py pretrained:kpn_t pretrained:dlkpn_t   # the shipped weights

Quality is measured on held-out LaneScenes (seed 1000 family) with fixed rain (seed 12345),
scaled to the image size; "on streaks" / "elsewhere" split the PSNR into the pixels RCFLane's
streak matte covers (R >= 0.1) and the rest (fog and darkening); "clean -> restored" is the
restorer on the same scenes without rain.
Timing on one clean 1238x374 held-out scene on the chosen device (adaptive DLKPN decides on the
content: on a clean scene its gate skips layer 2; on a rainy one it costs what full mode does).
"""

import argparse
import json
from functools import partial
from pathlib import Path

from depth.data import LaneScenes
from depth.data.scenes import EXPOSURE_RANGE
from kpn import load_restorer
from kpn.engine import parse_size
from kpn.evaluation.protocol import (
    KITTI_EVAL_SIZE,
    held_out_rain,
    held_out_scenes,
    quality,
    streak_mask,
)
from kpn.evaluation.tables import format_table
from kpn.evaluation.timing import ms_per_image
from kpn.models.kpn import DLKPN
from rainaug import preset_names


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoints", nargs="+")
    parser.add_argument("--images", type=int, default=8)
    parser.add_argument(
        "--size", default=(188, 621), type=parse_size, help="HxW of the held-out scenes"
    )
    parser.add_argument("--rain", default="rainkitti", choices=preset_names())
    parser.add_argument(
        "--exposure",
        nargs=2,
        type=float,
        default=EXPOSURE_RANGE,
        metavar=("LOW", "HIGH"),
        help="camera exposure range of the held-out scenes (1 1: all at exposure 1)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--adaptive", action="store_true", help="also DLKPN in adaptive mode")
    parser.add_argument("--no-timing", action="store_true", help="skip the ms / image column")
    parser.add_argument(
        "--repeats", type=int, default=3, help="timing: best of this many runs per model"
    )
    parser.add_argument("--json", help="also write the rows (with the settings) to this file")
    args = parser.parse_args()
    scenes = partial(LaneScenes, exposure=tuple(args.exposure))
    clean = held_out_scenes(scenes, args.images, args.size, args.seed, args.device)[0]
    layers = held_out_rain(clean, args.rain, return_layers=True)
    rainy, streaks = layers["output"], streak_mask(layers["rain"])
    rows = [{"method": "rainy input"} | quality(None, rainy, clean, streaks=streaks)]
    timing_scene = held_out_scenes(scenes, 1, KITTI_EVAL_SIZE, args.seed, args.device)[0]
    for path in args.checkpoints:
        model = load_restorer(path, args.device)
        modes = ["full", "adaptive"] if isinstance(model, DLKPN) and args.adaptive else [None]
        for mode in modes:
            if mode is not None:
                model.mode = mode
            name = getattr(model, "registry_name", type(model).__name__) + (
                f" ({mode})" if mode else ""
            )
            row = {"method": f"{name} [{path}]"} | quality(model, rainy, clean, streaks=streaks)
            row["clean_psnr"] = quality(model, clean, clean)["psnr"]
            if not args.no_timing:
                row["ms"] = ms_per_image(
                    model, device=args.device, repeats=args.repeats, image=timing_scene
                )
            rows.append(row)
    print(format_table(rows))
    if args.json:
        settings = {"images": args.images, "size": args.size, "rain": args.rain, "seed": args.seed}
        settings["exposure"] = list(args.exposure)
        Path(args.json).write_text(json.dumps({"settings": settings, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
