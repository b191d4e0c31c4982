"""Reproduce the paper's three tables on the embedded LaneScenes (no download), or on KITTI.

    python examples/reproduce_paper.py --quick                    # CPU, about 15 minutes
    python examples/reproduce_paper.py --device cuda              # full size: paper networks, GPU
    python examples/reproduce_paper.py --device cuda --kitti-raw RAW --kitti-gt GT \
        --split train.txt --eval-split eval.txt

Quick mode (CPU, about 15 minutes): the shipped kpn_t/dlkpn_t and LapDepth-R18 weights give
the restorer and depth rows; only the paper's baselines (briefly) and the end-to-end fine-tune of
KPNDepth(D), against a frozen same-steps control, train, in 3 seeds. Every Table 2 figure gets a
95 % bootstrap interval over the 64 held-out scenes (and the seeds), and the paper's questions
are answered where the intervals separate. Full mode trains every row: KPN, DLKPN and the
baselines on rain synthesised on the fly, LapDepth clean, with rain, with depth-guided fog
rain, behind the frozen KPN and DLKPN, and KPNDepth(D) fine-tuned end to end. Both write
OUT/README.md (tables, findings, figures, the paper's numbers beside ours), OUT/results.json
and the figures; rerunning resumes unfinished runs and re-evaluates.
"""

import argparse
import shlex
import sys

from paper.report import report
from paper.reproduce import ReproduceConfig, evaluate_all, plan, train_all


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
