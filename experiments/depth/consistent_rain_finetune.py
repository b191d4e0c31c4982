"""Self-supervised fine-tuning on rainy clips: one field of drops vs fresh drops every frame.

From the shipped clean LapDepth-R18 (lapdepth_r18.clean), each rain mode, each seed: STEPS
steps at 96x320, batch 4 of 256 clips of 3 LaneScenes frames (36 km/h, 10 Hz; rendered once
and rained afresh at every step), rained with physical
heavy rain (10-50 mm/h) on a wet road, either as one field of drops over the clip
(`PhysicalRainAug.sequence`) or drawn afresh for every frame (what per-frame augmentation
gives). No depth labels: Monodepth2's loss, the per-pixel minimum over the two neighbours of
0.85 (1 - SSIM) / 2 + 0.15 L1 between the middle frame and each neighbour warped through the
predicted depth and the known camera motion (metric, so no scale is lost), pixels the warp
leaves out masked, plus 1e-3 edge-aware smoothness of the mean-normalised inverse depth.

Test: Abs Rel on 64 held-out scenes (seed family 777) under physical heavy rain on a wet road
(``physical-wet:heavy``, its fixed held-out draw: a single frame of consistent rain is the same
image either way). A third run fine-tunes on the clean clips: what the loss alone does. 95 %
bootstrap intervals over scenes and seeds (`paper.stats`).

    python experiments/depth/consistent_rain_finetune.py [--steps 300] [--seeds 0 1 2] \
        [--modes consistent independent clean]

Resumable per run (a finished run's weights are kept under --root). Writes
experiments/depth/consistent_rain_finetune.json and prints the table the docs page quotes.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
import torch.nn.functional as F
from intervals import interval_table, print_table  # experiments/depth/intervals.py
from kornia.filters import spatial_gradient
from kornia.losses import ssim_loss
from paper.stats import compare
from realism_cross_test import TEST_SCENES, TEST_SEED, abs_rel  # the cross-test's test set
from torch import Tensor

from depth import create_model
from depth.data import LaneScenes
from depth.data.scenes import camera_intrinsics
from depth.train import DepthTrainConfig, held_out_rainy, poly_schedule
from rainaug import PhysicalRainAug

MODES = ("consistent", "independent", "clean")  # clean: the self-supervised loss alone
TEST_RAIN = "physical-wet:heavy"
SIZE, BATCH, FRAMES, SPEED_KMH, INTERVAL = (96, 320), 4, 3, 36.0, 0.1
CLIPS = 256  # training clips, rendered once (seed family 0) and rained afresh at every step


def warp(source: Tensor, depth: Tensor, moved: Tensor) -> tuple[Tensor, Tensor]:
    """``source`` seen from the target's pixels; ``moved``: target camera in source coordinates.

    The rig translates (LaneScenes drives straight): a target point P is P + moved at the source.
    """
    height, width = depth.shape[-2:]
    focal, cy, cx = camera_intrinsics(height, width, None)
    v, u = torch.meshgrid(
        torch.arange(height, dtype=depth.dtype), torch.arange(width, dtype=depth.dtype),
        indexing="ij",
    )  # fmt: skip
    z = depth[:, 0]
    x = (u - cx) / focal * z + moved[:, 0].view(-1, 1, 1)
    y = (v - cy) / focal * z + moved[:, 1].view(-1, 1, 1)
    zs = (z + moved[:, 2].view(-1, 1, 1)).clamp(min=0.1)
    grid = torch.stack(((cx + focal * x / zs + 0.5) / width * 2 - 1,
                        (cy + focal * y / zs + 0.5) / height * 2 - 1), -1)  # fmt: skip
    inside = (grid.abs() < 1).all(-1).unsqueeze(1)  # (B, 1, H, W)
    return F.grid_sample(source, grid, align_corners=False, padding_mode="border"), inside


def photometric(a: Tensor, b: Tensor) -> Tensor:
    """Monodepth2's per-pixel error ``(B, 1, H, W)``: 0.85 (1 - SSIM) / 2 + 0.15 L1."""
    ssim = ssim_loss(a, b, 3, reduction="none").mean(1, keepdim=True)
    return 0.85 * ssim + 0.15 * (a - b).abs().mean(1, keepdim=True)


def smoothness(depth: Tensor, image: Tensor) -> Tensor:
    """Edge-aware smoothness of the mean-normalised inverse depth (Monodepth2)."""
    disparity = 1 / depth
    disparity = disparity / disparity.mean((2, 3), keepdim=True)
    grad_d = spatial_gradient(disparity).abs().squeeze(1)  # (B, 2, H, W)
    grad_i = spatial_gradient(image).abs().mean(1)
    return (grad_d * torch.exp(-grad_i)).mean()


def self_supervised_loss(model, clip: Tensor, position: Tensor) -> Tensor:
    """The middle frame's loss against frames 0 and 2 (``clip``: (B, 3, C, H, W) rained)."""
    target = clip[:, 1]
    depth = model(target)
    errors = []
    for k in (0, 2):
        seen, inside = warp(clip[:, k], depth, position[:, 1] - position[:, k])
        errors.append(torch.where(inside, photometric(seen, target), 10.0))
    error = torch.minimum(*errors)
    mask = error < 10.0
    return error[mask].mean() + 1e-3 * smoothness(depth, target)


def rained(aug: PhysicalRainAug, clip: Tensor, depth: Tensor, mode: str) -> Tensor:
    dense = torch.where(depth > 0, depth, torch.inf)
    if mode == "clean":  # the control: what the self-supervised fine-tune does without rain
        return clip
    if mode == "consistent":
        return aug.sequence(clip, depth=dense, interval=INTERVAL)
    frames = [aug(clip[:, k], depth=dense[:, k]) for k in range(clip.shape[1])]
    return torch.stack(frames, 1)


def clip_pool(root: Path) -> tuple[Tensor, Tensor, Tensor]:
    """The training clips (clean), rendered once and kept under ``root``: every run's data."""
    path = root / "clips.pt"
    if not path.exists():
        scenes = LaneScenes(CLIPS, size=SIZE, seed=0)
        parts = [scenes.sequence(range(i, min(i + 16, CLIPS)), FRAMES, SPEED_KMH, INTERVAL)
                 for i in range(0, CLIPS, 16)]  # fmt: skip
        root.mkdir(parents=True, exist_ok=True)
        torch.save([torch.cat(p) for p in zip(*parts, strict=True)], path.with_suffix(".tmp"))
        path.with_suffix(".tmp").replace(path)
    return tuple(torch.load(path))


def fine_tune(root: Path, mode: str, seed: int, steps: int) -> Path:
    out = root / f"{mode}_s{seed}.pt"
    if out.exists():
        return out
    torch.manual_seed(seed)
    clips, depths, positions = clip_pool(root)
    model = create_model("lapdepth_r18", pretrained="clean").train()
    optimizer = torch.optim.AdamW(model.parameters(), lr=DepthTrainConfig.lr, weight_decay=1e-4)
    schedule = poly_schedule(optimizer, steps)
    aug = PhysicalRainAug("heavy", speed_kmh=SPEED_KMH, wetness=1.0, puddles=0.3, p=1.0)
    for step in range(steps):
        pick = torch.randint(CLIPS, (BATCH,))
        clip, depth, position = clips[pick], depths[pick], positions[pick]
        with torch.no_grad():
            clip = rained(aug, clip, depth, mode)
        loss = self_supervised_loss(model, clip, position)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        schedule.step()
        if step % 50 == 0:
            print(f"{mode} s{seed} step {step}: loss {loss.item():.4f}", flush=True)
    root.mkdir(parents=True, exist_ok=True)
    torch.save(model.state_dict(), out.with_suffix(".tmp"))
    out.with_suffix(".tmp").replace(out)  # atomic: a stopped run leaves no half file
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--root", default="runs/consistent_rain_finetune")
    parser.add_argument("--modes", nargs="+", choices=MODES, default=list(MODES))
    args = parser.parse_args()
    clean, gt = LaneScenes(TEST_SCENES, size=SIZE, seed=TEST_SEED).batch(range(TEST_SCENES))
    test = {"gt": gt, "wet": held_out_rainy(DepthTrainConfig(rain=TEST_RAIN), clean, gt)}
    base = create_model("lapdepth_r18", pretrained="clean")
    values = {"clean weights": {"wet": abs_rel(base, test, names=("wet",))["wet"][None]}}
    rows: dict[str, list[Tensor]] = {mode: [] for mode in args.modes}
    for seed in args.seeds:  # seed by seed, every mode: a stopped run has pairs to compare
        for mode in args.modes:
            model = create_model("lapdepth_r18")
            model.load_state_dict(torch.load(fine_tune(Path(args.root), mode, seed, args.steps)))
            rows[mode].append(abs_rel(model, test, names=("wet",))["wet"])
    for mode in args.modes:
        values[f"trained on {mode} clips"] = {"wet": torch.stack(rows[mode])}
    table, draws = interval_table(values, TEST_SCENES, len(args.seeds))
    print_table(table, "model")
    result = compare(draws["trained on consistent clips", "wet"],
                     draws["trained on independent clips", "wet"])  # fmt: skip
    print(f"consistent - independent: {result}")
    out = Path(__file__).with_suffix(".json")
    out.write_text(json.dumps({"table": table, "consistent_minus_independent": result}, indent=2))


if __name__ == "__main__":
    main()
