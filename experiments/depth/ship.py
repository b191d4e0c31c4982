"""Ship the LapDepth-R18 weights that ``experiments/depth/train_shipped.sh`` trained.

    python experiments/depth/ship.py [--root runs/depth_shipped] [--folder depth/weights]

Each stage's last checkpoint becomes ``FOLDER/lapdepth_r18.TAG.pt`` (fp16) with its card: the
training config, steps (the fine-tunes count the clean run's too), the run's held-out curve and
the metrics below on 64 held-out LaneScenes at 96x320 with the fixed ``rainkitti`` rain (the
main job's test set): clean input, and rainy input through the stage's restorer. Then the
training curves for the docs (``docs/img/depth_curves.png``; needs matplotlib).
"""

import argparse
from pathlib import Path

import torch

import depth
import kpn
from depth.data import LaneScenes
from kpn.engine import latest_checkpoint
from kpn.evaluation.protocol import held_out_rain, held_out_scenes
from kpn.hub.ship import ship_weights

TAGS = {"clean": None, "rain": None, "depth_fog": None, "kpn": "kpn_t", "dlkpn": "dlkpn_t"}
SAW = {
    "clean": "clean scenes, from scratch",
    "rain": "+ RCFLane rain (central fog)",
    "depth_fog": "+ RCFLane rain, fog from the scene depth",
    "kpn": "+ RCFLane rain behind the frozen kpn_t",
    "dlkpn": "+ RCFLane rain behind the frozen dlkpn_t",
}
NAME, SIZE, SCENES = "lapdepth_r18", (96, 320), 64


@torch.no_grad()
def held_out_metrics(checkpoint: Path, restorer: str | None) -> dict[str, dict[str, float]]:
    """Eigen metrics of one stage on the main job's held-out scenes, clean and rained."""
    model = depth.create_model(NAME, checkpoint=checkpoint)
    front = kpn.create_model(restorer, pretrained=True) if restorer else None
    pipeline = depth.KPNDepth(model, front).eval()
    clean, gt = held_out_scenes(LaneScenes, SCENES, SIZE, 0, "cpu")
    rainy = held_out_rain(clean)
    metrics = depth.DepthMetrics()
    results = {}
    for name, images in (("clean_input", clean), ("rainkitti_input", rainy)):
        metrics.reset()
        for i in range(0, SCENES, 16):
            metrics.update(pipeline(images[i : i + 16]), gt[i : i + 16])
        results[name] = metrics.compute()
    return results


def plot_curves(path: Path) -> None:
    """Held-out Abs Rel against step for every shipped tag (the fine-tunes after the clean run)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(7, 3.6))
    for tag in TAGS:
        card = depth.zoo.weight_card(NAME, tag)
        start = max(int(card.get("steps_before", 0)), 0)
        records = [r for r in card["history"] if "eval_abs_rel" in r]
        steps = [start + r["step"] for r in records]
        axis.plot(steps, [r["eval_abs_rel"] for r in records], ".-", label=tag)
    axis.set(xlabel="step", ylabel="held-out Abs Rel (log scale)", yscale="log")
    axis.set_title(
        "LapDepth-R18: clean from scratch, then each rain variant fine-tuned", fontsize=9
    )
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=90)
    plt.close(figure)


def markdown_table() -> str:
    """The docs' table of the shipped tags, from their cards."""
    lines = [
        "| tag | trained on | steps | clean input: Abs Rel / δ<1.25 | rainy input: Abs Rel / "
        "δ<1.25 |",
        "|---|---|---:|---:|---:|",
    ]
    for tag, restorer in TAGS.items():
        card = depth.zoo.weight_card(NAME, tag)
        steps = int(card["step"]) + max(int(card.get("steps_before", 0)), 0)
        clean, rainy = card["metrics"]["clean_input"], card["metrics"]["rainkitti_input"]
        through = f" (through {restorer})" if restorer else ""
        lines.append(
            f"| `{tag}` | {SAW[tag]} | {steps} | {clean['abs_rel']:.3f} / {clean['a1']:.3f} | "
            f"{rainy['abs_rel']:.3f} / {rainy['a1']:.3f}{through} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--root", default="runs/depth_shipped")
    parser.add_argument("--folder", default="depth/weights")
    parser.add_argument("--figure", default="docs/img/depth_curves.png")
    args = parser.parse_args()
    for tag, restorer in TAGS.items():
        checkpoint = latest_checkpoint(Path(args.root) / tag / "checkpoints")
        if checkpoint is None:
            raise SystemExit(f"ship: no checkpoint of stage {tag!r} under {args.root}")
        metrics = held_out_metrics(checkpoint, restorer)
        stem = f"{NAME}.{tag}"
        path = ship_weights(
            checkpoint, NAME, metrics, Path(args.folder), stem=stem, create=depth.create_model
        )
        print(f"{path}: clean Abs Rel {metrics['clean_input']['abs_rel']:.3f}, "
              f"rainy {metrics['rainkitti_input']['abs_rel']:.3f}")  # fmt: skip
    if Path(args.folder).resolve() == depth.zoo.WEIGHTS_DIR.resolve():
        plot_curves(Path(args.figure))
        print(markdown_table())


if __name__ == "__main__":
    main()
