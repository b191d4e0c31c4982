"""Does adversarial rain make depth more robust? Random vs adversarial rainkitti fine-tuning.

From the shipped clean LapDepth-R18, each seed: STEPS steps at 96x320, batch 4, on RCFLane's
``rainkitti`` either drawn at random (the realism cross-test's runs, the same config) or with
half of each batch ascended K steps towards the worst rain for the model
(``--adversarial-rain K``, `rainaug.adversarial`). Tested on 64 held-out scenes under
(a) the fixed held-out ``rainkitti`` draw, (b) the worst ``rainkitti`` a stronger attack (8
steps) finds against each model on the test scenes, (c) rain outside the training preset:
``heavy``, ``mixed`` and ``photoshop_heavy``. Abs Rel with 95 % bootstrap intervals over scenes
and seeds (`paper.stats`); the wall-clock of each run is logged.

    python experiments/depth/adversarial_rain.py [--steps 300] [--attack 2] [--seeds 0 1 2]
    python experiments/depth/adversarial_rain.py --restorer pretrained:dlkpn_t   # KPNDepth(D)
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from intervals import interval_table, print_table  # experiments/depth/intervals.py
from paper.stats import compare

from depth import KPNDepth, create_model
from depth.data import LaneScenes
from depth.losses import silog_loss
from depth.metrics import METRIC_NAMES, per_image_metrics
from depth.train import DepthTrainConfig, train
from kpn import load_restorer
from kpn.engine import load_checkpoint
from kpn.evaluation.protocol import held_out_rain
from rainaug import sample_preset
from rainaug.adversarial import adversarial_rcflane
from rainaug.functional import rcflane
from rainaug.photoshop import photoshop_rain, sample_photoshop

TEST_SCENES, TEST_SEED, STRONG_ATTACK = 64, 777, 8
ABS_REL = METRIC_NAMES.index("abs_rel")
TESTS = ("held-out rainkitti", "worst rainkitti (8-step attack)", "heavy", "mixed",
         "photoshop_heavy")  # fmt: skip


def fine_tune(out: Path, seed: int, steps: int, attack: int, restorer=None):
    last = out / "checkpoints" / f"ckpt_{steps:08d}.pt"
    start = time.perf_counter()
    if not last.exists():
        train(DepthTrainConfig.quick(
            rain="rainkitti", seed=seed, steps=steps, init="pretrained:clean", eval_every=steps,
            ckpt_every=100, eval_size=8, out=str(out), resume="auto", adversarial_rain=attack,
            restorer=restorer,
        ))  # fmt: skip
    return last, time.perf_counter() - start


def test_inputs(clean: torch.Tensor) -> dict[str, torch.Tensor]:
    generator = torch.Generator().manual_seed(5)
    photoshop = sample_photoshop(
        "photoshop_heavy", len(clean), *clean.shape[-2:], generator=generator
    )
    return {
        "held-out rainkitti": held_out_rain(clean),
        "heavy": held_out_rain(clean, "heavy"),
        "mixed": held_out_rain(clean, "mixed"),
        "photoshop_heavy": photoshop_rain(clean, photoshop),
    }


def abs_rel(model, clean, gt, inputs, batch: int = 8) -> dict[str, torch.Tensor]:
    model.eval()
    out = {name: [] for name in TESTS}
    generator = torch.Generator().manual_seed(11)
    for i in range(0, len(clean), batch):
        part, truth = clean[i : i + batch], gt[i : i + batch]
        start = sample_preset("rainkitti", len(part), *part.shape[-2:], generator=generator)

        def loss(rainy, truth=truth):
            return silog_loss(model(rainy), truth)

        worst = adversarial_rcflane(part, start, loss, steps=STRONG_ATTACK)
        rained = {name: x[i : i + batch] for name, x in inputs.items()}
        rained["worst rainkitti (8-step attack)"] = rcflane(part, worst)
        with torch.no_grad():
            for name in TESTS:
                values = per_image_metrics(model(rained[name]), truth)[0][:, ABS_REL]
                out[name].append(values)
    return {name: torch.cat(values) for name, values in out.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--attack", type=int, default=2)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument(
        "--restorer", help="KPNDepth: a frozen restorer in front (pretrained:dlkpn_t)"
    )
    args = parser.parse_args()
    clean, gt = LaneScenes(TEST_SCENES, size=(96, 320), seed=TEST_SEED).batch(range(TEST_SCENES))
    inputs = test_inputs(clean)
    roots = {
        "random rainkitti": Path("runs/realism_cross_test/rcflane_s{seed}"),  # the same runs
        f"adversarial rainkitti (K={args.attack})": Path("runs/adversarial_rain/adv_s{seed}"),
    }
    if args.restorer:  # behind the restorer: both rows trained here
        tag = args.restorer.removeprefix("pretrained:")
        roots = {
            row: Path(f"runs/adversarial_rain_{tag}/{row.split()[0]}_s{{seed}}") for row in roots
        }
    values, seconds = {}, {}
    for row, root in roots.items():
        rows = []
        for seed in args.seeds:
            attack = 0 if row.startswith("random") else args.attack
            out = Path(str(root).format(seed=seed))
            path, took = fine_tune(out, seed, args.steps, attack, args.restorer)
            seconds.setdefault(row, []).append(took)
            model = create_model("lapdepth_r18")
            model.load_state_dict(load_checkpoint(path)["state_dict"])
            if args.restorer:
                model = KPNDepth(model, load_restorer(args.restorer))
            rows.append(abs_rel(model, clean, gt, inputs))
        values[row] = {name: torch.stack([r[name] for r in rows]) for name in TESTS}
    stem = "adversarial_rain" + (
        f"_{args.restorer.removeprefix('pretrained:')}" if args.restorer else ""
    )
    report(values, len(args.seeds), seconds, Path(__file__).with_name(f"{stem}.json"))


def report(values, seeds: int, seconds, out: Path) -> None:
    table, draws = interval_table(values, TEST_SCENES, seeds)
    random, adversarial = list(values)
    verdicts = {test: compare(draws[adversarial, test], draws[random, test]) for test in TESTS}
    print_table(table, "fine-tuned on")
    for test, result in verdicts.items():
        print(f"adversarial - random on {test}: {result}")
    print("seconds per run (new runs only; 0 = reused):", seconds)
    record = {"table": table, "adversarial_minus_random": verdicts, "seconds": seconds}
    out.write_text(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
