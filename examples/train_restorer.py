"""Train a KPN/DLKPN restorer on rain synthesised on the device, inside the loop.

    python examples/train_restorer.py --quick                               # CPU, about 2 minutes
    python examples/train_restorer.py --model dlkpn_s --data scenes --rain rainkitti \
        --steps 20000 --batch 8 --crop 256x512 --device cuda
    python examples/train_restorer.py --data folder:path/to/clean/images --crop 256x256
    torchrun --nproc_per_node 4 examples/train_restorer.py --device cuda ...  # DDP, unchanged
    python examples/train_restorer.py --quick --resume auto                  # continue a run
"""

import argparse
import json

import kpn
from depth.data import LaneScenes
from kpn.engine import config_from_args, parse_size
from kpn.train import RestorerTrainConfig, train
from rainaug import PRESETS


def main() -> None:
    defaults = RestorerTrainConfig()
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--quick", action="store_true", help="small CPU run (dlkpn_t, 64x160, 400 steps)"
    )
    parser.add_argument("--model", choices=kpn.list_models())
    parser.add_argument("--data", help="'scenes' (default) or 'folder:PATH'")
    parser.add_argument("--rain", choices=sorted(PRESETS))
    parser.add_argument("--crop", type=parse_size, help="HxW training crops")
    for name in (
        "steps",
        "batch",
        "eval_every",
        "eval_size",
        "ckpt_every",
        "keep",
        "seed",
        "workers",
        "log_every",
    ):
        parser.add_argument(f"--{name.replace('_', '-')}", type=int)
    parser.add_argument("--lr", type=float)
    parser.add_argument(
        "--stage-targets", action="store_true", default=None, help="layer 1 learns o1"
    )
    parser.add_argument("--out", default=defaults.out)
    parser.add_argument("--device", default=defaults.device)
    parser.add_argument(
        "--resume", help="checkpoint path, or 'auto' for the newest in OUT/checkpoints"
    )
    parser.add_argument(
        "--skip-nonfinite", action="store_true", default=None, help="skip NaN/inf steps"
    )
    parser.add_argument(
        "--rank-logs", action="store_true", default=None, help="per-rank logs (DDP)"
    )
    args = vars(parser.parse_args())
    quick = args.pop("quick")
    config = config_from_args(RestorerTrainConfig, args, quick)
    metrics = train(config, scene_factory=LaneScenes)  # (length, size, seed) -> scenes
    print(json.dumps({"held_out": metrics}, indent=2))


if __name__ == "__main__":
    main()
