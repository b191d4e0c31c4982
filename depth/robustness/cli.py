"""``python -m depth.robustness``: score a model (and the reference), resumable, or the board."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

from depth.data.drivingstereo import WEATHERS
from depth.robustness.ladder import DENSE_DEPTH, LADDER, LADDER_VERSION
from depth.robustness.report import leaderboard, model_table, plot_curves, to_csv
from depth.robustness.score import evaluate, rank_agreement, robustness_scores


def build_model(name: str, restorer: str | None) -> torch.nn.Module:
    """A shipped or untrained depth model (``name``), behind a restorer (``pretrained:NAME``)."""
    from depth.framework import KPNDepth
    from depth.zoo import MODELS, create_model
    from kpn import load_restorer

    MODELS.check_name(name)
    model = create_model(name, pretrained=True)  # the shipped weights; a variant without raises
    return KPNDepth(model, load_restorer(restorer) if restorer else None).eval()


def load_data(args: argparse.Namespace, count: int, device) -> tuple[Tensor, Tensor, str, tuple]:
    """The scored set: held-out LaneScenes, a KITTI split's or a DrivingStereo weather set's.

    The first ``count`` images; with a DrivingStereo set, the real rain is its "clean" row.

    KITTI's and DrivingStereo's ground truth is sparse LiDAR: the corruptions that need dense
    depth (`DENSE_DEPTH`) are left out there, and the result says so.
    """
    from depth.data import DrivingStereoWeather, KITTIDepth, LaneScenes
    from kpn.engine import parse_size
    from kpn.evaluation.protocol import held_out_scenes

    given = [args.kitti_raw, args.kitti_gt, args.split]
    kept = tuple(name for name in LADDER if name not in DENSE_DEPTH)
    if args.drivingstereo:
        if any(given):
            raise ValueError("--drivingstereo: score one data set at a time, not with --kitti-*")
        dataset = DrivingStereoWeather(args.drivingstereo, args.weather)
        samples = [dataset[i] for i in range(min(count, len(dataset)))]
        images, depth = (torch.stack(x).to(device) for x in zip(*samples, strict=True))
        return images, depth, f"drivingstereo:{args.weather}", kept
    if not any(given):
        images, depth = held_out_scenes(LaneScenes, count, parse_size(args.size), 0, device)
        return images, depth, "lanescenes", tuple(LADDER)
    if not all(given):
        raise ValueError("--kitti-raw, --kitti-gt, --split: give all three for KITTI")
    for flag, folder in (("--kitti-raw", args.kitti_raw), ("--kitti-gt", args.kitti_gt)):
        if not Path(folder).is_dir():
            raise ValueError(f"{flag}: expected KITTI's folder, got {folder!r}")
    dataset = KITTIDepth(args.kitti_raw, args.kitti_gt, args.split, mode="eval")
    samples = [dataset[i] for i in range(min(count, len(dataset)))]
    images, depth = (torch.stack(x).to(device) for x in zip(*samples, strict=True))
    return images, depth, f"kitti:{Path(args.split).name}", kept


def _progress(label: str, corruptions: tuple[str, ...]):
    """A progress bar over the ladder's steps (tqdm, from the [examples] extra), else lines."""
    steps = sum(len(LADDER[name].severities) for name in corruptions)
    try:
        from tqdm import tqdm
    except ImportError:  # stay usable without it: one line a step

        class Lines:
            def set_postfix_str(self, step: str) -> None:
                print(f"  {label}: {step}", file=sys.stderr)

            def update(self) -> None: ...

            def close(self) -> None: ...

        return Lines()
    return tqdm(total=steps, desc=label, unit="step", file=sys.stderr)


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Score ``args.model`` (and the reference), resuming from OUT/NAME.json of this version."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    count = 16 if args.quick else args.images
    try:
        device = torch.empty(0, device=args.device).device
    except (RuntimeError, ValueError) as error:
        raise ValueError(f"--device: {args.device!r} is not usable here ({error})") from None
    images, depth, data, corruptions = load_data(args, count, device)
    settings = {"version": LADDER_VERSION, "images": count, "size": args.size, "data": data}

    def scored(name: str, restorer: str | None) -> dict[str, Any]:
        label = name if restorer is None else f"{name}+{restorer.removeprefix('pretrained:')}"
        path = out / f"{label}.json"
        if path.is_file():
            kept = json.loads(path.read_text())
            if kept.get("settings") == settings:
                return kept
            if kept.get("settings", {}).get("version") != LADDER_VERSION:
                raise ValueError(
                    f"out: {path} was scored with {kept.get('settings', {}).get('version')!r}; "
                    f"this ladder is {LADDER_VERSION!r}: use another --out"
                )
        model = build_model(name, restorer).to(device)
        bar = None if args.quiet else _progress(label, corruptions)
        tell = None if bar is None else (lambda step: bar.set_postfix_str(step) or bar.update())
        result = evaluate(model, images, depth, corruptions=corruptions, progress=tell)
        if bar is not None:
            bar.close()
        result |= {"settings": settings, "label": label}
        path.with_suffix(".tmp").write_text(json.dumps(result, indent=1))
        path.with_suffix(".tmp").replace(path)
        return result

    reference = scored(args.reference, None)
    if args.leaderboard:
        kept = [json.loads(p.read_text()) for p in sorted(out.glob("*.json"))]
        kept = [r for r in kept if r.get("settings") == settings]
        print(leaderboard(kept, reference))
        (out / "all.csv").write_text(to_csv(kept))
        if args.plot:
            plot_curves(kept, args.plot)
        agreement = rank_agreement(kept) if len(kept) >= 3 else {}  # ranks need a few models
        print("\nSpearman rank correlation of the models' mean Abs Rel between corruptions:")
        print("\n".join(f"- {a} / {b}: {rho:+.2f}" for (a, b), rho in agreement.items()))
        return reference
    result = scored(args.model, args.restorer)
    scores = robustness_scores(result, reference)
    print(model_table(result["label"], result, scores))
    return result | {"scores": scores, "reference": args.reference}


def parser() -> argparse.ArgumentParser:
    """The command line."""
    cli = argparse.ArgumentParser(
        prog="python -m depth.robustness", description=__doc__.split("\n")[0]
    )
    cli.add_argument("--model", default="lapdepth_r18", help="a depth variant or variant.TAG")
    cli.add_argument("--restorer", help="a restorer in front: pretrained:NAME or a checkpoint")
    cli.add_argument("--reference", default="lapdepth_r18", help="the mCE's reference model")
    cli.add_argument("--images", type=int, default=64, help="held-out LaneScenes scored")
    cli.add_argument("--size", default="96x320", help="HxW of the scenes")
    cli.add_argument("--quick", action="store_true", help="16 images")
    cli.add_argument("--out", default="results/robustness", help="a JSON of every number per model")
    cli.add_argument("--quiet", action="store_true", help="no progress lines")
    cli.add_argument("--device", default="cpu", help="where the scenes, rain and models run")
    cli.add_argument("--plot", help="with --leaderboard: the severity curves as a PNG")
    cli.add_argument("--kitti-raw", help="KITTI raw data (with --kitti-gt and --split)")
    cli.add_argument("--kitti-gt", help="KITTI's annotated depth")
    cli.add_argument("--split", help="the Eigen test list (rgb gt focal per line)")
    cli.add_argument("--drivingstereo", help="DrivingStereo's root with its weather sets")
    cli.add_argument(
        "--weather", default="rainy", choices=WEATHERS, help="with --drivingstereo: the set"
    )
    cli.add_argument(
        "--leaderboard", action="store_true", help="print every model scored in --out, by mCE"
    )
    return cli


def main(argv: list[str] | None = None) -> int:
    """Run the ladder; exit code 2 on bad input."""
    args = parser().parse_args(argv)
    try:
        run(args)
    except (ValueError, TypeError) as error:
        print(f"depth.robustness: {error}", file=sys.stderr)
        return 2
    return 0
