"""Train a KPN/DLKPN restorer on rain synthesised on the device, inside the loop.

    python examples/train_restorer.py --quick                               # CPU, about 2 minutes
    python examples/train_restorer.py --model dlkpn_s --data scenes --rain rainkitti \
        --steps 20000 --batch 8 --crop 256x512 --device cuda
    python examples/train_restorer.py --data folder:path/to/clean/images --crop 256x256
    python examples/train_restorer.py --data 3*scenes+deadleaves --rain mixed
    python examples/train_restorer.py --data 3*pairs:Rain200H/train+scenes \
        --eval-data pairs:Rain200H/test --crop 128x128                   # a benchmark's pairs
    torchrun --nproc_per_node 4 examples/train_restorer.py --device cuda ...  # DDP, unchanged
    python examples/train_restorer.py --quick --resume auto                  # continue a run
    python examples/train_restorer.py --model dlkpn_t --init pretrained:dlkpn_t ...  # fine-tune
    python examples/train_restorer.py --model dlkpn_t --init pretrained:dlkpn_t \
        --model-kwargs '{"gate": true}' --gate-only --gate-weight 1 ...   # fit a rain gate
    python examples/train_restorer.py --model dlkpn_t --init pretrained:dlkpn_t --init-matching \
        --model-kwargs '{"lean": true}' --train-only layer2 ...   # a new layer 2, layer 1 kept
    python examples/train_restorer.py ... --teacher pretrained:dlkpn_t   # distil from a restorer
"""

import argparse
import json
import sys
from functools import partial

import kpn
from depth.data import LaneScenes
from depth.data.scenes import EXPOSURE_RANGE
from kpn.data.rain import rain_names
from kpn.engine import add_training_arguments, config_from_args, parse_size, run_trainer
from kpn.training.trainer import RestorerTrainConfig, train


def main() -> int:
    defaults = RestorerTrainConfig()
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_training_arguments(parser, defaults)
    parser.add_argument("--model", choices=kpn.list_models())
    parser.add_argument(
        "--model-kwargs", type=json.loads, help="JSON keyword arguments, e.g. '{\"affine\": false}'"
    )
    parser.add_argument(
        "--data",
        default="scenes",
        help="'scenes' (the example's default), 'deadleaves', 'folder:PATH', 'pairs:PATH' (a "
        "benchmark's own rainy/clean pairs), or several sharing each batch by weight, e.g. "
        "3*scenes+deadleaves or 3*pairs:Rain200H/train+scenes",
    )
    parser.add_argument(
        "--eval-data", help="held-out set: 'pairs:PATH' (default: the first data source, rained)"
    )
    parser.add_argument(
        "--rain",
        help=f"rain by name, several by weight ('mixed+photoshop_heavy'); names: {rain_names()}",
    )
    parser.add_argument("--crop", type=parse_size, help="HxW training crops")
    parser.add_argument(
        "--stage-targets", action="store_true", default=None, help="layer 1 learns o1"
    )
    parser.add_argument(
        "--init",
        help="fine-tune from a checkpoint, 'pretrained:NAME' or a weight card FOLDER/NAME.json "
        "(fresh optimiser)",
    )
    parser.add_argument("--clean-fraction", type=float, help="share of images left clean")
    parser.add_argument(
        "--color-jitter", type=float, help="colour jitter of clean images, strength 0-1 (0)"
    )
    parser.add_argument(
        "--jitter-kept-only",
        action="store_true",
        default=None,
        help="jitter only the images left clean, never the rained ones",
    )
    parser.add_argument(
        "--scene-exposure",
        type=float,
        nargs=2,
        metavar=("LOW", "HIGH"),
        default=EXPOSURE_RANGE,
        help=f"camera exposure range of the scenes (default {EXPOSURE_RANGE}); pass it again "
        "when resuming",
    )
    parser.add_argument(
        "--streak-weight", type=float, help="extra L1 weight of streak pixels, 1 + w * R (0)"
    )
    parser.add_argument(
        "--gate-weight", type=float, help="weight of DLKPN's rain-gate classification loss (0)"
    )
    parser.add_argument(
        "--gate-only",
        action="store_true",
        default=None,
        help="train only the rain gate; the restorer keeps its --init weights",
    )
    parser.add_argument(
        "--train-only",
        nargs="+",
        metavar="PART",
        help="train only these parts of the model (e.g. layer2); the rest keep --init's weights",
    )
    parser.add_argument(
        "--init-matching",
        action="store_true",
        default=None,
        help="load only the --init tensors that fit the model (e.g. a new layer 2)",
    )
    parser.add_argument(
        "--teacher",
        help="distil: a trained restorer (checkpoint, card or pretrained:NAME) whose output is a "
        "second target",
    )
    parser.add_argument(
        "--teacher-weight", type=float, help="weight of the loss to the teacher's output (0.5)"
    )
    return run_trainer("train_restorer.py", parser, run)


def run(args: dict) -> None:
    quick, exposure = args.pop("quick"), tuple(args.pop("scene_exposure"))
    if args["train_only"] is not None:
        args["train_only"] = tuple(args["train_only"])
    config = config_from_args(RestorerTrainConfig, args, quick)
    scenes = partial(LaneScenes, exposure=exposure)
    metrics = train(config, scene_factory={"scenes": scenes})  # deadleaves: built in
    print(json.dumps({"held_out": metrics}, indent=2))


if __name__ == "__main__":
    sys.exit(main())
