"""What does raining on the fly cost a depth training step? From one run, on one device.

    python benchmarks/bench_train.py [--device cuda] [--size 352x704] [--batch 4] [--repeats 3] \
        [--amp bf16] [--channels-last] [--compile]

Times a lapdepth_r18 training step (forward, SILog, backward, AdamW) on a pre-rained batch, and
the same step with RCFLaneAug (rainkitti) applied to the clean batch inside it, as the trainers
do, in the precision, memory layout and compile mode the trainers' flags of the same names set
(RCFLane itself stays float32 and eager). Target: on-the-fly rain adds <= 10% to the step.
"""

from __future__ import annotations

import argparse
import statistics

import torch
from benchmarks_common import best_ms, depth_training_step

from depth import create_model
from depth.data import LaneScenes
from kpn.engine import parse_size
from kpn.engine.precision import AMP_MODES, Precision, prepare_model
from rainaug import RCFLaneAug


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--size", default="352x704")
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--model", default="lapdepth_r18")
    parser.add_argument("--amp", default="off", choices=sorted(AMP_MODES))
    parser.add_argument("--channels-last", action="store_true")
    parser.add_argument("--compile", action="store_true")
    args = parser.parse_args()
    height, width = parse_size(args.size)
    clean, depth = LaneScenes(args.batch, (height, width)).batch(range(args.batch), args.device)
    rain = RCFLaneAug.from_preset("rainkitti").to(args.device)
    pre_rained = rain(clean)
    model = prepare_model(create_model(args.model).to(args.device), args.channels_last).train()
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4)
    step_model = _as_trained(model, args)

    def on_the_fly():
        with torch.no_grad():
            return rain(clean)

    # Warm both up, then interleave single timed steps so drift on a noisy machine hits both alike.
    plain_step = depth_training_step(step_model, optimizer, pre_rained, depth)
    rained_step = depth_training_step(step_model, optimizer, on_the_fly, depth)
    plain_step(), rained_step()
    plain, rained = [], []
    for _ in range(args.repeats):
        plain.append(best_ms(plain_step, 1, args.device))
        rained.append(best_ms(rained_step, 1, args.device))
    plain_ms, rained_ms = statistics.median(plain), statistics.median(rained)
    rain_ms = best_ms(on_the_fly, args.repeats, args.device)
    threads = torch.get_num_threads()
    print(
        f"device={args.device} threads={threads} {args.model} batch={args.batch} {height}x{width} "
        f"amp={args.amp} channels_last={args.channels_last} compile={args.compile}"
    )
    print(f"{'step on pre-rained batch':<32}{plain_ms:>10.1f} ms (median of {args.repeats})")
    print(f"{'step with on-device RCFLaneAug':<32}{rained_ms:>10.1f} ms (median of {args.repeats})")
    print(
        f"{'overhead (medians)':<32}{100 * (rained_ms / plain_ms - 1):>10.1f} %  (target <= 10 %)"
    )
    share = 100 * rain_ms / plain_ms
    print(f"{'RCFLaneAug alone':<32}{rain_ms:>10.1f} ms = {share:.1f} % of the step")


def _as_trained(model, args):
    """``model`` called as the trainers call it: compiled if asked, in the layout and autocast."""
    compiled = torch.compile(model) if args.compile else model
    precision = Precision(args.amp, torch.device(args.device).type)

    def forward(x):
        if args.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        with precision.autocast():
            return compiled(x).float()

    return forward


if __name__ == "__main__":
    main()
