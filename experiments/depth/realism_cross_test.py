"""Does realism matter here? LapDepth fine-tuned on RCFLane, physical and wet-road physical rain.

From the shipped clean LapDepth-R18 (lapdepth_r18.clean), each training rain, each seed: STEPS
steps at 96x320, batch 4 (the shipped rain weights' size), then Abs Rel on 64 held-out scenes
(another seed family than any training scene) under each test rain: RCFLane's ``rainkitti``
(the held-out draw every table uses), physical heavy rain (10-50 mm/h, its fixed held-out
draw) and the same on a wet road (``physical-wet:heavy``). Intervals: 95 % bootstrap over
scenes and seeds (`paper.stats`), paired between rows.

    python experiments/depth/realism_cross_test.py [--steps 300] [--seeds 0 1 2] [--device cpu]

Resumable: a finished run is skipped (its last checkpoint exists). Writes
experiments/depth/realism_cross_test.json and prints the table the docs page quotes.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
from intervals import interval_table, print_table  # experiments/depth/intervals.py
from paper.stats import compare

from depth import create_model
from depth.data import LaneScenes
from depth.metrics import METRIC_NAMES, per_image_metrics
from depth.train import DepthTrainConfig, held_out_rainy, train
from kpn.engine import load_checkpoint

TRAIN_RAINS = {"rcflane": "rainkitti", "physical": "physical:heavy", "wet": "physical-wet:heavy"}
TEST_SCENES, TEST_SEED = 64, 777  # seed family of the test scenes (training uses 0..2 + pool)
ABS_REL = METRIC_NAMES.index("abs_rel")


def run_dir(root: Path, rain: str, seed: int) -> Path:
    return root / f"{rain}_s{seed}"


def fine_tune(root: Path, rain: str, seed: int, steps: int, device: str) -> Path:
    out = run_dir(root, rain, seed)
    last = out / "checkpoints" / f"ckpt_{steps:08d}.pt"
    if not last.exists():
        config = DepthTrainConfig.quick(
            rain=TRAIN_RAINS[rain], seed=seed, steps=steps, init="pretrained:clean",
            eval_every=steps, ckpt_every=100, eval_size=8, out=str(out), resume="auto",
            device=device,
        )  # fmt: skip
        train(config)
    return last


@torch.no_grad()
def abs_rel(model, test: dict[str, torch.Tensor], batch: int = 8, names=tuple(TRAIN_RAINS)):
    """Per-scene Abs Rel of ``model`` under each test rain ``names`` (keys of ``test``)."""
    model.eval()
    out = {}
    for name in names:
        rainy, values = test[name], []
        for i in range(0, rainy.shape[0], batch):
            pred = model(rainy[i : i + batch])
            values.append(per_image_metrics(pred, test["gt"][i : i + batch])[0][:, ABS_REL])
        out[name] = torch.cat(values)
    return out


def test_set(device: str) -> dict[str, torch.Tensor]:
    clean, gt = LaneScenes(TEST_SCENES, size=(96, 320), seed=TEST_SEED).batch(
        range(TEST_SCENES), device
    )
    sets = {"gt": gt}
    for name, rain in TRAIN_RAINS.items():
        sets[name] = held_out_rainy(DepthTrainConfig(rain=rain), clean, gt)
    return sets


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--root", default="runs/realism_cross_test")
    args = parser.parse_args()
    root, test = Path(args.root), test_set(args.device)
    values: dict[str, dict[str, torch.Tensor]] = {}
    base = create_model("lapdepth_r18", pretrained="clean").to(args.device)
    values["clean weights"] = {k: v[None] for k, v in abs_rel(base, test).items()}
    for rain in TRAIN_RAINS:
        rows = []
        for seed in args.seeds:
            state = load_checkpoint(fine_tune(root, rain, seed, args.steps, args.device))
            model = create_model("lapdepth_r18").to(args.device)
            model.load_state_dict(state["state_dict"])
            rows.append(abs_rel(model, test))
        values[f"trained on {rain}"] = {k: torch.stack([r[k] for r in rows]) for k in TRAIN_RAINS}
    report(values, len(args.seeds))


def report(values: dict[str, dict[str, torch.Tensor]], seeds: int) -> None:
    table, draws = interval_table(values, TEST_SCENES, seeds)
    comparisons = {
        test: compare(draws["trained on physical", test], draws["trained on rcflane", test])
        for test in TRAIN_RAINS
    }
    print_table(table, "model")
    for test, result in comparisons.items():
        print(f"physical - rcflane on {test}: {result}")
    out = Path(__file__).with_suffix(".json")
    out.write_text(json.dumps({"table": table, "physical_minus_rcflane": comparisons}, indent=2))


if __name__ == "__main__":
    main()
