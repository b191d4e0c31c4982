"""What adversarial rain costs: a depth training step with random rain vs with K ascent steps.

    python benchmarks/bench_adversarial.py [--device cpu] [--batch 4] [--size 96x320] [--repeats 5]

One LapDepth-R18 training step (forward, SILog, backward, AdamW) on LaneScenes, rained by a
random ``rainkitti`` draw, or by a draw first ascended K steps against the model's SILog
(`rainaug.adversarial.adversarial_rcflane`, the model in eval mode, as
``examples/train_depth.py --adversarial-rain K`` does), in one run, each method's best of
``--repeats``; the ratio is the side-by-side figure.
"""

from __future__ import annotations

import argparse
import time

import torch

from depth import create_model
from depth.data import LaneScenes
from depth.losses import silog_loss
from rainaug import sample_preset
from rainaug.adversarial import adversarial_rcflane
from rainaug.functional import rcflane


def step(model, optimizer, clean, gt, attack: int) -> None:
    params = sample_preset("rainkitti", len(clean), *clean.shape[-2:])
    if attack:
        model.eval()
        params = adversarial_rcflane(
            clean, params, lambda rainy: silog_loss(model(rainy), gt), steps=attack
        )
        model.train()
    with torch.no_grad():
        rainy = rcflane(clean, params, validate=False)
    loss = silog_loss(model(rainy), gt)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--size", default="96x320")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--attacks", type=int, nargs="+", default=[0, 1, 2, 4])
    args = parser.parse_args()
    height, width = (int(v) for v in args.size.split("x"))
    clean, gt = LaneScenes(args.batch, size=(height, width)).batch(range(args.batch), args.device)
    model = create_model("lapdepth_r18", pretrained="clean").to(args.device).train()
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-5)
    sync = torch.cuda.synchronize if args.device.startswith("cuda") else (lambda: None)
    best = {}
    for _ in range(args.repeats):  # the methods take turns: a noisy minute hits them all alike
        for attack in args.attacks:
            step(model, optimizer, clean, gt, attack)  # warm
            sync()
            start = time.perf_counter()
            step(model, optimizer, clean, gt, attack)
            sync()
            best[attack] = min(best.get(attack, float("inf")), time.perf_counter() - start)
    print(f"device={args.device} threads={torch.get_num_threads()} batch={args.batch} {args.size}")
    print(f"{'rain':<22}{'ms/step':>10}{'vs random':>11}")
    for attack in args.attacks:
        name = "random" if attack == 0 else f"adversarial, K={attack}"
        ratio = best[attack] / best[args.attacks[0]]
        print(f"{name:<22}{1e3 * best[attack]:>10.1f}{ratio:>10.2f}x")


if __name__ == "__main__":
    main()
