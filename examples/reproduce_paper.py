"""Reproduce the paper's three tables on the embedded LaneScenes (no download), or on KITTI.

    python examples/reproduce_paper.py --quick                    # CPU, about 14 minutes
    python examples/reproduce_paper.py --device cuda              # full size: paper networks, GPU
    python examples/reproduce_paper.py --device cuda --kitti-raw RAW --kitti-gt GT \
        --split train.txt --eval-split eval.txt

Trains KPN, DLKPN and the baselines on rain synthesised on the fly (quick mode: the shipped
KPN/DLKPN weights), LapDepth clean, with rain, with depth-guided fog rain, behind the frozen
KPN and DLKPN, and KPNDepth(D) fine-tuned end to end; then writes OUT/README.md (tables,
figures, the paper's numbers beside ours), OUT/results.json and the figures. Rerunning resumes
unfinished runs and re-evaluates.
"""

import argparse
import shlex
import sys

from depth.report import report
from depth.reproduce import ReproduceConfig, evaluate_all, plan, train_all


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small CPU run")
    parser.add_argument("--out", default="results")
    parser.add_argument("--device", default="auto")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--kitti-raw")
    parser.add_argument("--kitti-gt")
    parser.add_argument("--split")
    parser.add_argument("--eval-split")
    args = parser.parse_args()
    if args.kitti_raw and not (args.kitti_gt and args.split and args.eval_split):
        parser.error("--kitti-raw needs --kitti-gt, --split and --eval-split")
    config = ReproduceConfig(**vars(args))
    runs = plan(config)
    train_all(runs)
    results = evaluate_all(config, runs)
    command = "python examples/reproduce_paper.py " + shlex.join(sys.argv[1:])
    print(f"wrote {report(config, runs, results, command.strip())}")


if __name__ == "__main__":
    main()
