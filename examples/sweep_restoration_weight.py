"""How much restoration loss should end-to-end fine-tuning keep? A sweep of λ.

    python examples/sweep_restoration_weight.py --quick --weights 0 0.3 1 3

Runs after ``reproduce_paper.py`` (same ``--out`` and ``--quick``): each λ fine-tunes
KPNDepth(D) from the reproduction's ``kpndepth_d`` run exactly as its ``kpndepth_d_joint`` run
does, on ``silog + λ · L1(restored, clean)``, then reports on the reproduction's test set the
depth (Abs Rel, δ<1.25) and what became of the restorer (PSNR of its output vs the clean image).
λ = 0 lets depth gradients alone reshape the restorer. The control row trains the same extra
steps with the restorer frozen: what the extra steps alone give.
"""

import argparse
import dataclasses
import json
from pathlib import Path

import torch
from paper.reproduce import ReproduceConfig, ShippedDepth, plan, resolved, test_set, weights_of

import depth
import kpn
from depth.framework import KPNDepth
from depth.metrics import eigen_metrics
from depth.train import train
from kpn.metrics import psnr


@torch.no_grad()
def scores(pipeline: KPNDepth, data: dict) -> dict[str, float]:
    """Abs Rel and δ<1.25 of the pipeline, PSNR of its restorer, on the test set."""
    pipeline = pipeline.eval()
    depth = eigen_metrics(pipeline(data["rainy"]), data["depth"])
    restored = pipeline.restore(data["rainy"])
    return {
        "abs_rel": depth["abs_rel"],
        "a1": depth["a1"],
        "psnr": float(psnr(restored, data["clean"]).mean()),
    }


def start_pipeline(run) -> KPNDepth:
    """KPNDepth(D) as the fine-tunes start: the shipped weights (quick) or the trained run."""
    if isinstance(run, ShippedDepth):
        restorer = kpn.create_model("dlkpn_t", pretrained=True)
        return KPNDepth(depth.create_model(run.model, pretrained=run.tag), restorer)
    return KPNDepth.from_checkpoints(weights_of(run))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="results")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--weights", type=float, nargs="+", default=[0.0, 0.3, 1.0, 3.0])
    args = parser.parse_args()
    config = ReproduceConfig(out=args.out, quick=args.quick, device="cpu")
    runs = plan(config)
    data = test_set(config, runs, torch.device("cpu"))
    rows = [{"weight": "start (kpndepth_d)"} | scores(start_pipeline(runs["kpndepth_d"]), data)]
    joint = runs.get("kpndepth_d_joint") or runs["kpndepth_d_joint_s0"]  # quick: seed 0's
    control = dataclasses.replace(
        joint, finetune_restorer=False, out=str(Path(args.out) / "runs" / "joint_frozen")
    )
    train(resolved(control, runs))
    rows.append(
        {"weight": "frozen, same extra steps"}
        | scores(KPNDepth.from_checkpoints(weights_of(control)), data)
    )
    for weight in args.weights:
        out = Path(args.out) / "runs" / f"joint_weight_{weight:g}"
        run = dataclasses.replace(joint, restoration_weight=weight, out=str(out))
        train(resolved(run, runs))
        rows.append({"weight": weight} | scores(KPNDepth.from_checkpoints(weights_of(run)), data))
    print("| λ | Abs Rel | δ<1.25 | restorer PSNR (dB) |\n|---|---:|---:|---:|")
    for row in rows:
        print(f"| {row['weight']} | {row['abs_rel']:.3f} | {row['a1']:.3f} | {row['psnr']:.2f} |")
    (Path(args.out) / "restoration_weight_sweep.json").write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
