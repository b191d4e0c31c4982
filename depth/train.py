"""Depth training with rain synthesised on the device, inside the loop.

Clean batches (LaneScenes rendered on the device, or KITTI from a DataLoader) are rained there by
:class:`~rainaug.RCFLaneAug` (central fog, or fog from the scene's depth with ``depth_fog``),
passed through the restorer (frozen, as in the paper, or fine-tuned with the depth model:
``finetune_restorer``), then the depth model. One
function, :func:`train`, runs single-process or under torchrun (DDP) unchanged; rank 0 logs,
evaluates and saves. ``examples/train_depth.py`` is its command line.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from depth.data import KITTIDepth, LaneScenes
from depth.framework import KPNDepth
from depth.losses import gradient_loss, silog_loss
from depth.metrics import DepthMetrics
from depth.models import MODELS
from kpn.engine import (
    Distributed,
    JsonlLogger,
    LoopSettings,
    Precision,
    StepLoader,
    StepScenes,
    fused_optimizer_options,
    load_checkpoint,
    model_state,
    prepare_model,
    progress_bar,
    restore_training,
    resume_state,
    run_loop,
    save_checkpoint,
    setup_distributed,
    training_state,
    wrap_for_training,
)
from kpn.evaluation import held_out_rain, held_out_scenes, load_restorer
from kpn.train import SCENE_POOL
from rainaug import RCFLaneAug


@dataclass
class DepthTrainConfig:
    """Everything a run needs; saved in every checkpoint as a plain dict."""

    model: str = "lapdepth_r18"
    restorer: str | None = None  # a kpn checkpoint or "pretrained:NAME" put in front (frozen)
    # End to end: train the restorer too, on silog + restoration_weight * L1(restored, clean),
    # at its own learning rate (small: it starts trained, and depth gradients alone would let
    # it drift from restoring towards whatever helps the depth model).
    finetune_restorer: bool = False
    restorer_lr: float = 1e-5
    restoration_weight: float = 1.0
    depth_fog: bool = False  # training rain's fog from the scene depth: td = exp(-fog_lambda * d)
    init: str | None = None  # start the depth model from this depth checkpoint (a fine-tune)
    data: str = "scenes"  # "scenes" or "kitti"
    raw_root: str | None = None
    gt_root: str | None = None
    split: str | None = None
    eval_split: str | None = None
    rain: str = "rainkitti"
    size: tuple[int, int] = (352, 704)  # scene render size / KITTI training crop
    steps: int = 2000
    batch: int = 4
    lr: float = 1e-4
    weight_decay: float = 1e-2
    gradient_weight: float = 0.0
    eval_every: int = 500
    eval_size: int = 16
    ckpt_every: int = 500
    keep: int = 3
    log_every: int = 10
    out: str = "runs/depth"
    seed: int = 0
    device: str = "auto"
    workers: int = 2
    resume: str | None = None  # a checkpoint path, or "auto" for the newest in out/checkpoints
    max_depth: float = 80.0
    skip_nonfinite: bool = False  # skip (and count) NaN/inf steps instead of stopping
    amp: str = "off"  # "bf16" or "fp16": autocast the model (fp16 adds a GradScaler)
    channels_last: bool = False  # channels-last memory layout for the model and its input
    compile: bool = False  # torch.compile the model for the training step (not for evaluation)
    rank_logs: bool = False  # every rank logs its own loss and final weights (DDP diagnostics)

    @classmethod
    def quick(cls, **overrides: Any) -> DepthTrainConfig:
        """A CPU run of a couple of minutes: small images, few steps."""
        base = {
            "size": (96, 320),
            "steps": 300,
            "batch": 4,
            "eval_every": 100,
            "eval_size": 8,
            "ckpt_every": 100,
        }
        return cls(**(base | overrides))


def poly_schedule(optimizer: torch.optim.Optimizer, steps: int, power: float = 0.9):
    """LapDepth's polynomial learning-rate decay to 1% of the initial rate."""
    return torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda step: max(0.01, (1 - min(step, steps) / steps) ** power)
    )


def scene_batches(config: DepthTrainConfig, dist: Distributed) -> StepScenes:
    """LaneScenes training batches rendered on the device, resumable at a step."""
    scenes = LaneScenes(
        SCENE_POOL, size=tuple(config.size), seed=config.seed, max_depth=config.max_depth
    )
    return StepScenes(scenes, config.batch, dist)


def kitti_batches(config: DepthTrainConfig, dist: Distributed) -> StepLoader:
    """KITTI training batches, resumable at a step."""
    for name in ("raw_root", "gt_root", "split"):
        if getattr(config, name) is None:
            raise ValueError(f"{name}: required with data='kitti'")
    dataset = KITTIDepth(config.raw_root, config.gt_root, config.split, "train", tuple(config.size))
    return StepLoader(dataset, config.batch, config.seed, dist, config.workers)


def held_out_set(config: DepthTrainConfig, device: torch.device) -> tuple[Tensor, Tensor, Tensor]:
    """Fixed evaluation batch: ``(clean, rainy, depth)`` with fixed scenes and fixed rain seeds."""
    if config.data == "kitti" and config.eval_split:
        dataset = KITTIDepth(config.raw_root, config.gt_root, config.eval_split, "eval")
        samples = [dataset[i] for i in range(min(config.eval_size, len(dataset)))]
        clean, depth = (torch.stack(x).to(device) for x in zip(*samples, strict=True))
    else:
        size, seed = tuple(config.size), config.seed
        clean, depth = held_out_scenes(
            LaneScenes, config.eval_size, size, seed, device, max_depth=config.max_depth
        )
    return clean, held_out_rain(clean, config.rain), depth


@torch.no_grad()
def evaluate(
    model: nn.Module, rainy: Tensor, depth: Tensor, batch: int, max_depth: float
) -> dict[str, float]:
    """Eigen metrics and SILog of ``model`` on a fixed set."""
    was_training = model.training
    model.eval()
    metrics, losses = DepthMetrics(max_depth=max_depth), []
    for i in range(0, rainy.shape[0], batch):
        pred = model(rainy[i : i + batch])
        metrics.update(pred, depth[i : i + batch])
        losses.append(float(silog_loss(pred, depth[i : i + batch])))
    model.train(was_training)
    return metrics.compute() | {"silog": sum(losses) / len(losses)}


def build_model(config: DepthTrainConfig, device: torch.device) -> KPNDepth:
    """The depth model (fresh, or ``init``'s weights) behind the restorer if one is given."""
    depth_model = MODELS.create(config.model, max_depth=config.max_depth)
    if config.init:
        state = load_checkpoint(config.init)
        if state.get("model") != config.model:
            raise ValueError(
                f"init: {config.init!r} holds a {state.get('model')!r} model, not {config.model!r}"
            )
        depth_model.load_state_dict(state["state_dict"])
    if config.finetune_restorer and not config.restorer:
        raise ValueError("finetune_restorer: needs a restorer (--restorer)")
    restorer = load_restorer(config.restorer) if config.restorer else None
    return KPNDepth(depth_model, restorer, freeze_restorer=not config.finetune_restorer).to(device)


def param_groups(config: DepthTrainConfig, model: KPNDepth) -> list[dict[str, Any]]:
    """The depth model at ``lr``; a fine-tuned restorer at ``restorer_lr``."""
    groups = [{"params": list(model.depth_model.parameters()), "lr": config.lr}]
    if config.finetune_restorer:
        groups.append({"params": list(model.restorer.parameters()), "lr": config.restorer_lr})
    return groups


def train(config: DepthTrainConfig) -> dict[str, Any]:
    """Run (or resume) a training run; returns the last held-out metrics."""
    dist = setup_distributed(config.device)
    out = Path(config.out)
    torch.manual_seed(config.seed + dist.rank)  # per-rank rain and augmentation draws
    model = prepare_model(build_model(config, dist.device), config.channels_last)
    precision = Precision(config.amp, dist.device.type)
    optimizer = torch.optim.AdamW(
        param_groups(config, model),
        lr=config.lr,
        weight_decay=config.weight_decay,
        **fused_optimizer_options(dist.device),
    )
    scheduler = poly_schedule(optimizer, config.steps)
    step = _maybe_resume(
        config, model, optimizer, scheduler, dist.device, dist.rank, precision.scaler
    )
    wrapped = wrap_for_training(model, dist, config.compile)
    batches = (kitti_batches if config.data == "kitti" else scene_batches)(config, dist)
    rain = RCFLaneAug.from_preset(config.rain).to(dist.device)
    logger = JsonlLogger(out / "log.jsonl", enabled=dist.is_main)
    held_out = held_out_set(config, dist.device) if dist.is_main else None
    progress = progress_bar(config.steps, step, dist.is_main, "train depth")
    metrics: dict[str, Any] = {}
    model.train()

    def compute_loss(step: int) -> Tensor:
        clean, depth = batches.get(step)
        with torch.no_grad():
            rainy = rain(clean, depth=depth) if config.depth_fog else rain(clean)
        if config.channels_last:
            rainy = rainy.contiguous(memory_format=torch.channels_last)
        with precision.autocast():
            pred, restored = wrapped(rainy, return_restored=True)
        pred = pred.float()  # the loss in float32
        loss = silog_loss(pred, depth)
        if config.gradient_weight:
            loss = loss + config.gradient_weight * gradient_loss(pred, depth)
        if config.finetune_restorer:
            restoration = (restored.float() - clean).abs().mean()
            loss = loss + config.restoration_weight * restoration
        return loss

    def evaluate_now(step: int) -> None:
        metrics.clear()
        metrics.update(evaluate(model, held_out[1], held_out[2], config.batch, config.max_depth))
        logger.log(step=step, **{f"eval_{k}": v for k, v in metrics.items()})
        _save_figure(model, held_out, out / f"depth_step{step:06d}.png", config.max_depth)

    def save(step: int) -> None:
        state = _training_state(config, model, optimizer, scheduler, step, precision.scaler)
        save_checkpoint(out / "checkpoints", state, config.keep)

    run_loop(
        step,
        LoopSettings.of(config),
        compute_loss,
        optimizer,
        scheduler,
        dist,
        logger,
        evaluate=evaluate_now,
        save=save,
        precision=precision,
        progress=progress,
        model=model,
    )
    return metrics


def _training_state(config, model, optimizer, scheduler, step, scaler) -> dict[str, Any]:
    state = training_state(model.depth_model, optimizer, scheduler, step, asdict(config), scaler)
    state["restorer"] = config.restorer
    if config.finetune_restorer:  # the restorer trained too: its weights belong to this run
        state["restorer_state"] = model_state(model.restorer)
    return state


def _maybe_resume(config, model, optimizer, scheduler, device, rank, scaler=None) -> int:
    state = resume_state(config.resume, config.out, device)
    if state is None:
        return 0  # nothing to resume ("auto" before the first checkpoint): a fresh start
    if state.get("model") != config.model:
        raise ValueError(
            f"resume: the checkpoint holds a {state.get('model')!r} model, not {config.model!r}"
        )
    if config.finetune_restorer:
        model.restorer.load_state_dict(state["restorer_state"]["state_dict"])
    return restore_training(
        state, model.depth_model, optimizer, scheduler, config.seed, rank, scaler
    )


@torch.no_grad()
def _save_figure(model: KPNDepth, held_out, path: Path, max_depth: float, rows: int = 3) -> None:
    """Columns: rainy | restored | predicted depth | ground truth, first held-out scenes."""
    from depth.viz import depth_figure

    _, rainy, depth = (x[:rows] for x in held_out)
    was_training = model.training
    model.eval()
    restored, pred = model.restore(rainy), model(rainy)
    model.train(was_training)
    depth_figure(
        path,
        [rainy, restored, pred, depth],
        ["rainy", "restored", "prediction", "ground truth"],
        max_depth,
    )


__all__ = ["DepthTrainConfig", "evaluate", "held_out_set", "train"]
