"""Depth training with rain synthesised on the device, inside the loop.

Clean batches (LaneScenes rendered on the device, or KITTI from a DataLoader) are rained there by
`rainaug.RCFLaneAug` (central fog, or fog from the scene's depth with ``depth_fog``), or with
``rain="physical:R"`` by `rainaug.PhysicalRainAug` at R mm/h (a number, ``LOW-HIGH`` or a WMO
class) in front of the scenes' exact depth,
passed through the restorer (frozen, as in the paper, or fine-tuned with the depth model:
``finetune_restorer``), then the depth model. One
function, `train`, runs single-process or under torchrun (DDP) unchanged; rank 0 logs,
evaluates and saves. ``examples/train_depth.py`` is its command line.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from depth.data import KITTIDepth, LaneScenes
from depth.framework import KPNDepth
from depth.losses import gradient_loss, silog_loss
from depth.metrics import DepthMetrics
from depth.models import MODELS, create_model
from kpn import load_restorer
from kpn.engine import (
    Distributed,
    StepLoader,
    StepScenes,
    fused_optimizer_options,
    load_checkpoint,
    model_state,
)
from kpn.engine.skeleton import Task, TrainConfig, fit
from kpn.engine.sources import SCENE_POOL
from kpn.evaluation.protocol import held_out_rain, held_out_scenes
from rainaug import (
    PRESETS,
    PhysicalRainAug,
    physical_rain,
    sample_physical,
    sample_preset,
)
from rainaug.adversarial import (
    PHYSICAL_FIELDS,
    adversarial_physical,
    adversarial_rcflane,
    mix_params,
)
from rainaug.functional import rcflane
from rainaug.grammar import WET_ROAD, parse_rain

HELD_OUT_PHYSICAL_SEED = 20240613  # the fixed draw of the held-out physical rain


@dataclass
class DepthTrainConfig(TrainConfig):
    """Everything a depth run needs (the shared fields: `kpn.engine.TrainConfig`).

    ``init`` is a depth checkpoint to start the depth model from, or ``pretrained:TAG`` for the
    shipped weights of ``model`` with that tag (`depth.create_model`).
    """

    model: str = "lapdepth_r18"
    restorer: str | None = None  # a kpn checkpoint or "pretrained:NAME" put in front (frozen)
    # End to end: train the restorer too, on silog + restoration_weight * L1(restored, clean),
    # at its own learning rate (small: it starts trained, and depth gradients alone would let
    # it drift from restoring towards whatever helps the depth model).
    finetune_restorer: bool = False
    restorer_lr: float = 1e-5
    restoration_weight: float = 1.0
    depth_fog: bool = False  # training rain's fog from the scene depth: td = exp(-fog_lambda * d)
    data: str = "scenes"  # "scenes" or "kitti"
    raw_root: str | None = None
    gt_root: str | None = None
    split: str | None = None
    eval_split: str | None = None
    rain: str = "rainkitti"  # an RCFLane preset, or "physical:R" (mm/h, LOW-HIGH, or a class)
    # Adversarial rain (rainaug.adversarial): this many ascent steps on the rain's parameters
    # (RCFLane's, or physical rain's) against the model's own SILog, for a share adversarial_mix
    # of each batch (0: random rain)
    adversarial_rain: int = 0
    adversarial_mix: float = 0.5
    size: tuple[int, int] = (352, 704)  # scene render size / KITTI training crop
    batch: int = 4
    lr: float = 1e-4
    weight_decay: float = 1e-2
    gradient_weight: float = 0.0
    eval_every: int = 500
    eval_size: int = 16
    ckpt_every: int = 500
    out: str = "runs/depth"
    max_depth: float = 80.0

    def __post_init__(self) -> None:
        """The shared checks, then the size, depth range and rain."""
        super().__post_init__()
        size = tuple(self.size)
        if (
            len(size) != 2
            or any(isinstance(v, bool) or not isinstance(v, int) for v in size)
            or min(size) < 32
        ):
            raise ValueError(f"size (--size): expected HxW of at least 32x32, got {self.size!r}")
        if not (isinstance(self.max_depth, int | float) and 1e-3 < self.max_depth < 1e6):
            raise ValueError(
                f"max_depth (--max-depth): expected metres > 0, got {self.max_depth!r}"
            )
        if physical_rate(self.rain) is not None and self.depth_fog:  # a bad rain raises here too
            raise ValueError(
                f"depth_fog (--depth-fog): RCFLane's depth-guided fog; with {self.rain} the "
                "rain's extinction already follows the scene depth"
            )
        self._check_adversarial()

    @property
    def _physical(self) -> bool:
        return physical_rate(self.rain) is not None

    def _check_adversarial(self) -> None:
        steps, flag = self.adversarial_rain, "adversarial_rain (--adversarial-rain)"
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
            raise ValueError(f"{flag}: expected ascent steps >= 0, got {steps!r}")
        if steps and self._physical and parse_rain(self.rain, RAIN_KINDS).terms[0].light:
            raise ValueError(
                f"{flag}: ascends the streaks' parameters of physical:R, not the lens and light "
                f"of {self.rain!r}"
            )
        if steps and (self.rain == "none" or (self.rain not in PRESETS and not self._physical)):
            presets = sorted(set(PRESETS) - {"none"})
            raise ValueError(
                f"{flag}: needs rain to ascend, an RCFLane preset of {presets} or physical:R "
                f"as --rain, got {self.rain!r}"
            )
        if not steps and self.adversarial_mix != type(self).adversarial_mix:
            raise ValueError(
                "adversarial_mix (--adversarial-mix): the share of adversarial rain needs "
                "--adversarial-rain STEPS > 0"
            )
        if not 0 <= self.adversarial_mix <= 1:
            raise ValueError(
                f"adversarial_mix (--adversarial-mix): expected a share in [0, 1], "
                f"got {self.adversarial_mix!r}"
            )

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
            raise ValueError(f"{name} (--{name.replace('_', '-')}): required with --data kitti")
    dataset = KITTIDepth(config.raw_root, config.gt_root, config.split, "train", tuple(config.size))
    return StepLoader(dataset, config.batch, config.seed, dist, config.workers)


RAIN_KINDS = ("rcflane", "physical")  # what the depth trainer renders


def physical_rate(rain: str) -> tuple[float, float] | None:
    """The rain-rate range of ``"physical:R"`` (``R``, ``LOW-HIGH`` or a class); None for RCFLane.

    ``rain`` is one rain of the one grammar, `rainaug.grammar` (an RCFLane preset or mixture, or
    physical rain); anything else is refused by name.

    Examples:
        >>> physical_rate("physical:10-50"), physical_rate("physical:heavy"), physical_rate("light")
        ((10.0, 50.0), (10.0, 50.0), None)
    """
    (term,) = parse_rain(rain, RAIN_KINDS, single=True).terms
    return term.rain_rate


def dense(depth: Tensor) -> Tensor:
    """The scenes' depth with 0 (sky, ground beyond ``max_depth``) as ``inf``: far away."""
    return torch.where(depth > 0, depth, torch.full_like(depth, float("inf")))


def training_rain(config: DepthTrainConfig, device: torch.device):
    """``rain(clean, depth)``: the training rain, RCFLane or physical, on the device."""
    spec = parse_rain(config.rain, RAIN_KINDS, single=True)
    if spec.needs_depth and config.data == "kitti":
        raise ValueError(
            f"rain: {config.rain} needs dense depth for occlusion; KITTI's ground truth is "
            "sparse LiDAR (train on the scenes, or fill the depth first)"
        )
    # scenes and KITTI load in [0, 1]: no pixel check (it would read every batch)
    rain = spec.augmentation(validate=False, depth_fog=config.depth_fog).to(device)
    return lambda clean, depth: rain(clean, depth=dense(depth) if spec.needs_depth else depth)


def held_out_rainy(config: DepthTrainConfig, clean: Tensor, depth: Tensor) -> Tensor:
    """The fixed held-out rain of ``config.rain`` (one seeded draw, physical or RCFLane)."""
    rate = physical_rate(config.rain)
    if rate is None:
        return held_out_rain(clean, config.rain)
    (term,) = parse_rain(config.rain, RAIN_KINDS, single=True).terms
    if term.light is not None:  # the conditions draw from the global RNG: seeded in a fork
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(HELD_OUT_PHYSICAL_SEED)
            return term.augmentation()(clean, depth=dense(depth))
    generator = torch.Generator().manual_seed(HELD_OUT_PHYSICAL_SEED)
    road = WET_ROAD if term.wet else {}
    params = sample_physical(clean.shape[0], rate, generator=generator, **road)
    return physical_rain(clean, dense(depth), params)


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
    return clean, held_out_rainy(config, clean, depth), depth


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
    if config.init and config.init.startswith("pretrained:"):  # shipped weights, by tag
        tag = config.init.removeprefix("pretrained:")
        shipped = create_model(config.model, pretrained=tag, max_depth=config.max_depth)
        depth_model.load_state_dict(shipped.state_dict())
    elif config.init:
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
    return fit(config, DepthTask(config))


class DepthTask(Task):
    """Clean batches -> rain on the device -> (restorer ->) depth model -> SILog."""

    label = "train depth"

    def __init__(self, config: DepthTrainConfig) -> None:
        self.config = config

    def build(self, dist: Distributed) -> KPNDepth:
        """The pipeline (see `build_model`), its data, rain and held-out set."""
        config = self.config
        model = build_model(config, dist.device)
        self.batches = (kitti_batches if config.data == "kitti" else scene_batches)(config, dist)
        self.rain = training_rain(config, dist.device)
        self.model = model  # unwrapped: the adversarial rain's ascent runs it directly
        self.held_out = held_out_set(config, dist.device) if dist.is_main else None
        return model

    def optimizers(self, model: KPNDepth, dist: Distributed):
        """AdamW over `param_groups`; LapDepth's polynomial decay."""
        config = self.config
        options = fused_optimizer_options(dist.device)
        groups = param_groups(config, model)
        optimizer = torch.optim.AdamW(groups, weight_decay=config.weight_decay, **options)
        return optimizer, poly_schedule(optimizer, config.steps)

    def loss(self, step: int, forward) -> Tensor:
        """SILog (+ gradient and restoration terms when asked) on this step's rained batch."""
        config = self.config
        clean, depth = self.batches.get(step)
        if config.adversarial_rain:
            rainy = self.adversarial_rainy(clean, depth)
        else:
            with torch.no_grad():
                rainy = self.rain(clean, depth)
        pred, restored = forward(rainy, return_restored=True)
        loss = silog_loss(pred, depth)
        if config.gradient_weight:
            loss = loss + config.gradient_weight * gradient_loss(pred, depth)
        if config.finetune_restorer:
            loss = loss + config.restoration_weight * (restored - clean).abs().mean()
        return loss

    def adversarial_rainy(self, clean: Tensor, depth: Tensor) -> Tensor:
        """This step's rain: a random draw, ascended on a share of the batch against SILog.

        The ascent runs the model itself, not its DDP wrapper (each rank attacks its own batch,
        no gradient is synchronised), in eval mode (batch norm keeps the training batches'
        statistics, not the attack's) and float32; the step then trains as usual.
        """
        config, model = self.config, self.model
        model.eval()
        try:
            random, worst, render = self._attack(
                clean, depth, lambda x: silog_loss(model(x), depth)
            )
        finally:
            model.train()
        chosen = torch.rand(clean.shape[0]) < config.adversarial_mix  # drawn on the host
        with torch.no_grad():
            return render(mix_params(random, worst, chosen))

    def _attack(self, clean: Tensor, depth: Tensor, loss):
        """A random draw, its worst case for ``loss`` and ``render(params)``: RCFLane or physical.

        Physical rain ascends rain rate, exposure, wind, drop gain and airlight within the
        training augmentation's ranges (`rainaug.adversarial.adversarial_physical`).
        """
        config, steps, batch = self.config, self.config.adversarial_rain, clean.shape[0]
        rate = physical_rate(config.rain)
        if rate is None:
            fog = depth if config.depth_fog else None
            params = sample_preset(config.rain, batch, *clean.shape[-2:])
            worst = adversarial_rcflane(
                clean, params, loss, preset=config.rain, steps=steps, depth=fog
            )
            return params, worst, lambda p: rcflane(clean, p, depth=fog, validate=False)
        scene = dense(depth)
        ranges = PhysicalRainAug(rain_rate=rate).ranges
        params = sample_physical(batch, rate)
        bounds = {name: ranges[name] for name in PHYSICAL_FIELDS}
        worst = adversarial_physical(clean, scene, params, loss, bounds=bounds, steps=steps)
        return params, worst, lambda p: physical_rain(clean, scene, p, validate=False)

    def evaluate(self, step: int, model: KPNDepth) -> dict[str, float]:
        """Eigen metrics and SILog on the held-out set; the figure of its first scenes."""
        config, (_, rainy, depth) = self.config, self.held_out
        figure = Path(config.out) / f"depth_step{step:06d}.png"
        _save_figure(model, self.held_out, figure, config.max_depth)
        return evaluate(model, rainy, depth, config.batch, config.max_depth)

    def saved_module(self, model: KPNDepth) -> nn.Module:
        """The depth model: a checkpoint's ``model`` is a depth model, whatever is in front."""
        return model.depth_model

    def extra_state(self, model: KPNDepth) -> dict[str, Any]:
        """Which restorer was in front, and its weights when it trained too."""
        state: dict[str, Any] = {"restorer": self.config.restorer}
        if self.config.finetune_restorer:  # the restorer trained too: its weights are this run's
            state["restorer_state"] = model_state(model.restorer)
        return state

    def load_state(self, state: dict[str, Any], model: KPNDepth) -> None:
        """A fine-tuned restorer's weights back from the checkpoint."""
        if self.config.finetune_restorer:
            model.restorer.load_state_dict(state["restorer_state"]["state_dict"])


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


__all__ = ["DepthTrainConfig", "evaluate", "held_out_set", "physical_rate", "train"]
