"""Restorer training on rain synthesised on the fly: clean batches -> device -> RCFLaneAug -> KPN.

One function, :func:`train`, runs single-process or under torchrun unchanged; rank 0 evaluates
on a fixed held-out set (fixed scenes, fixed rain seeds), logs, draws figures and saves.
``examples/train_restorer.py`` is its command line.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch
from kornia.io import ImageLoadType, load_image
from torch import Tensor, nn
from torch.utils.data import Dataset

import kpn
from kpn.engine import (
    Distributed,
    JsonlLogger,
    LoopSettings,
    Precision,
    StepLoader,
    StepScenes,
    fused_optimizer_options,
    load_checkpoint,
    prepare_model,
    progress_bar,
    restore_training,
    resume_state,
    run_loop,
    save_checkpoint,
    setup_distributed,
    training_state,
    unwrapped,
    wrap_for_training,
)
from kpn.evaluation import HELD_OUT_RAIN_SEED, held_out_rain, held_out_scenes
from kpn.metrics import psnr, ssim
from kpn.models import DLKPN
from kpn.pretrained import load_pretrained
from kpn.viz import write_grid
from rainaug import RCFLaneAug, RCFLaneParams
from rainaug.functional import rcflane

SCENE_POOL = 1_000_000
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


@dataclass
class RestorerTrainConfig:
    """Everything a restorer run needs; saved in every checkpoint as a plain dict."""

    model: str = "dlkpn_s"
    model_kwargs: dict[str, Any] = field(default_factory=dict)  # e.g. {"affine": False}
    data: str = "scenes"  # "scenes", "deadleaves", "folder:PATH", or "3*scenes+deadleaves"
    rain: str = "rainkitti"
    crop: tuple[int, int] = (128, 256)
    steps: int = 2000
    batch: int = 8
    lr: float | None = None  # None: the model's recipe (kpn.recipe(model).lr)
    stage_targets: bool = False  # supervise DLKPN's layer 1 with RCFLane's o1 (rain only)
    # Share of training images left clean: the restorer learns to leave clean input alone, which
    # is what makes DLKPN's adaptive severity (how much layer 1 changes the image) meaningful.
    clean_fraction: float = 0.1
    eval_every: int = 250
    eval_size: int = 8
    ckpt_every: int = 250
    keep: int = 3
    log_every: int = 10
    out: str = "runs/restorer"
    seed: int = 0
    device: str = "auto"
    workers: int = 2
    resume: str | None = None
    # Start from these weights (a checkpoint path or "pretrained:NAME") with a fresh optimiser
    # and schedule: a fine-tune. A resumed run's own checkpoint wins over it.
    init: str | None = None
    skip_nonfinite: bool = False  # skip (and count) NaN/inf steps instead of stopping
    amp: str = "off"  # "bf16" or "fp16": autocast the model (fp16 adds a GradScaler)
    channels_last: bool = False  # channels-last memory layout for the model and its input
    compile: bool = False  # torch.compile the model for the training step (not for evaluation)
    rank_logs: bool = False  # every rank logs its own loss and final weights (DDP diagnostics)

    @classmethod
    def quick(cls, **overrides: Any) -> RestorerTrainConfig:
        """A CPU run of about two minutes."""
        base = {"model": "dlkpn_t", "crop": (64, 160), "steps": 400, "batch": 4, "eval_every": 200}
        return cls(**(base | {"ckpt_every": 200, "eval_size": 8} | overrides))


class ImageFolderCrops(Dataset):
    """Random crops of the PNG/JPEG images under a folder (recursive), as clean ``(3, h, w)``."""

    def __init__(self, root: str | Path, crop: tuple[int, int]) -> None:
        root = Path(root)
        self.files = sorted(p for p in root.rglob("*") if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise ValueError(f"data: no PNG/JPEG image under {root}")
        self.crop = crop

    def __len__(self) -> int:
        return len(self.files)

    def __getitem__(self, index: int) -> Tensor:
        image = load_image(self.files[index], ImageLoadType.RGB32)
        height, width = self.crop
        if image.shape[-2] < height or image.shape[-1] < width:
            raise ValueError(f"{self.files[index]}: smaller than the crop {self.crop}")
        top = int(torch.randint(0, image.shape[-2] - height + 1, ()))
        left = int(torch.randint(0, image.shape[-1] - width + 1, ()))
        return image[:, top : top + height, left : left + width].contiguous()


SceneFactory = Callable[[int, tuple[int, int], int], Any]  # (length, size, seed) -> scenes
Sources = SceneFactory | Mapping[str, SceneFactory] | None


def clean_batches(config: RestorerTrainConfig, dist: Distributed, sources: Sources):
    """The training source named by ``config.data``: one name, or several joined by ``+``.

    Each name is ``folder:PATH`` or a key of ``sources`` (``{"scenes": LaneScenes,
    "deadleaves": DeadLeaves}``; a bare factory counts as ``"scenes"``), optionally weighted as
    ``N*name``. Several sources share every batch in proportion to their weights (e.g.
    ``3*scenes+deadleaves``: three quarters scenes); the batch must divide evenly.
    """
    names, shares = zip(*(_share(part) for part in config.data.split("+")), strict=True)
    if config.batch % sum(shares):
        raise ValueError(
            f"batch: expected a multiple of the {sum(shares)} shares of {config.data!r}, "
            f"got {config.batch}"
        )
    sizes = [share * config.batch // sum(shares) for share in shares]
    parts = [
        _source(name, size, k, config, dist, sources)
        for k, (name, size) in enumerate(zip(names, sizes, strict=True))
    ]
    return parts[0] if len(parts) == 1 else _Concatenated(parts)


def _share(part: str) -> tuple[str, int]:
    """``"3*scenes"`` -> ``("scenes", 3)``; ``"scenes"`` -> ``("scenes", 1)``."""
    count, star, name = part.partition("*")
    if not star:
        return part, 1
    if not count.isdigit() or int(count) < 1:
        raise ValueError(f"data: expected N*SOURCE with N >= 1, got {part!r}")
    return name, int(count)


def _source(name: str, batch: int, k: int, config, dist: Distributed, sources: Sources):
    if name.startswith("folder:"):
        dataset = ImageFolderCrops(name.removeprefix("folder:"), tuple(config.crop))
        return StepLoader(dataset, batch, config.seed + k, dist, config.workers)
    factory = _factory(name, sources)
    scenes = factory(SCENE_POOL, tuple(config.crop), config.seed + k)
    return _ImagesOnly(StepScenes(scenes, batch, dist))


def _factory(name: str, sources: Sources) -> SceneFactory:
    known = {"scenes": sources} if callable(sources) else dict(sources or {})
    if name not in known:
        raise ValueError(
            f"data: expected 'folder:PATH' or a source in {sorted(known)} (joined by '+'), "
            f"got {name!r}; pass scene factories such as depth.data.LaneScenes as sources"
        )
    return known[name]


class _ImagesOnly:
    """Keep the images of (image, depth, ...) scene batches: restorers need clean images only."""

    def __init__(self, source: StepScenes) -> None:
        self.source = source

    def get(self, step: int) -> tuple[Tensor]:
        return self.source.get(step)[:1]


class _Concatenated:
    """One batch from several sources, concatenated along the batch."""

    def __init__(self, parts: list) -> None:
        self.parts = parts

    def get(self, step: int) -> tuple[Tensor]:
        return (torch.cat([part.get(step)[0] for part in self.parts]),)


def held_out_set(
    config: RestorerTrainConfig, device: torch.device, sources: Sources = None
) -> dict[str, Tensor]:
    """Fixed clean images of the first data source, their fixed rain and RCFLane's layers."""
    first = _share(config.data.split("+")[0])[0]
    if first.startswith("folder:"):
        dataset = ImageFolderCrops(first.removeprefix("folder:"), tuple(config.crop))
        with torch.random.fork_rng(devices=[]):  # fixed crops; the training RNG is left alone
            torch.manual_seed(HELD_OUT_RAIN_SEED)
            clean = torch.stack([dataset[i % len(dataset)] for i in range(config.eval_size)])
        clean = clean.to(device)
    else:
        factory = _factory(first, sources)
        size, count = tuple(config.crop), config.eval_size
        clean = held_out_scenes(factory, count, size, config.seed, device)[0]
    return held_out_rain(clean, config.rain, return_layers=True) | {"clean": clean}


def forward_stages(model: nn.Module, rainy: Tensor) -> dict[str, Tensor]:
    """``{"om", "of"}`` for a DLKPN, ``{"of"}`` for a single-layer restorer."""
    if isinstance(unwrapped(model), DLKPN):
        return model(rainy, return_stages=True)
    return {"of": model(rainy)}


@torch.no_grad()
def evaluate(model: nn.Module, held_out: dict[str, Tensor], batch: int) -> dict[str, float]:
    """PSNR/SSIM of the rainy input and of each stage on the held-out set."""
    was_training = model.training
    model.eval()
    rainy, clean = held_out["output"], held_out["clean"]
    outputs: dict[str, list[Tensor]] = {}
    for i in range(0, rainy.shape[0], batch):
        for name, value in forward_stages(model, rainy[i : i + batch]).items():
            if name in ("om", "of"):
                outputs.setdefault(name, []).append(value)
    model.train(was_training)
    results = {"psnr_rainy": float(psnr(rainy, clean)), "ssim_rainy": float(ssim(rainy, clean))}
    for name, chunks in outputs.items():
        restored = torch.cat(chunks)
        results |= {
            f"psnr_{name}": float(psnr(restored, clean)),
            f"ssim_{name}": float(ssim(restored, clean)),
        }
    return results


def train(config: RestorerTrainConfig, scene_factory: Sources = None) -> dict[str, float]:
    """Run (or resume) a restorer training run; returns the last held-out metrics.

    ``scene_factory(length, size, seed)`` builds the procedural scenes of ``data="scenes"``,
    e.g. ``depth.data.LaneScenes``; a mapping of such factories names several sources
    (``{"scenes": LaneScenes, "deadleaves": DeadLeaves}``) for ``data="scenes+deadleaves"``.
    """
    dist = setup_distributed(config.device)
    out = Path(config.out)
    torch.manual_seed(config.seed + dist.rank)
    model = kpn.create_model(config.model, **config.model_kwargs)
    _initialise(model, config)
    prepare_model(model.to(dist.device), config.channels_last)
    precision = Precision(config.amp, dist.device.type)
    recipe = kpn.recipe(config.model)
    lr = recipe.lr if config.lr is None else config.lr
    optimizer = recipe.build_optimizer(
        model.parameters(), lr, **fused_optimizer_options(dist.device)
    )
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(
        optimizer, config.steps, eta_min=lr / 100
    )
    step = _maybe_resume(config, model, optimizer, scheduler, dist, precision.scaler)
    wrapped = wrap_for_training(model, dist, config.compile)
    batches = clean_batches(config, dist, scene_factory)
    rain = RCFLaneAug.from_preset(config.rain, p=1 - config.clean_fraction).to(dist.device)
    logger = JsonlLogger(out / "log.jsonl", enabled=dist.is_main)
    held_out = held_out_set(config, dist.device, scene_factory) if dist.is_main else None
    progress = progress_bar(config.steps, step, dist.is_main, f"train {config.model}")
    metrics: dict[str, float] = {}
    model.train()

    def compute_loss(step: int) -> Tensor:
        (clean,) = batches.get(step)
        rainy, layer1_target = _rain(rain, clean, config.stage_targets)
        if config.channels_last:
            rainy = rainy.contiguous(memory_format=torch.channels_last)
        with precision.autocast():
            stages = forward_stages(wrapped, rainy)
        stages = {k: v.float() for k, v in stages.items() if k in ("om", "of")}  # loss in fp32
        return recipe.loss(stages, clean, layer1_target)

    def evaluate_now(step: int) -> None:
        metrics.clear()
        metrics.update(evaluate(model, held_out, config.batch))
        logger.log(step=step, **{f"eval_{k}": v for k, v in metrics.items()})
        _save_figure(model, held_out, out / f"restored_step{step:06d}.png")

    def save(step: int) -> None:
        state = training_state(model, optimizer, scheduler, step, asdict(config), precision.scaler)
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
        progress=progress,
        model=model,
        precision=precision,
    )
    return metrics


def _rain(rain: RCFLaneAug, clean: Tensor, stage_targets: bool) -> tuple[Tensor, Tensor | None]:
    """Rainy batch, and RCFLane's ``o1`` (rain only) when layer 1 gets a stage target."""
    with torch.no_grad():
        if not stage_targets:
            return rain(clean), None
        drawn = rain.forward_parameters(clean.shape)
        layers = rcflane(clean, RCFLaneParams.from_dict(drawn), return_layers=True)
        rained = (drawn["batch_prob"] > 0.5).to(clean.device).view(-1, 1, 1, 1)  # RCFLaneAug's p
        return torch.where(rained, layers["output"], clean), torch.where(
            rained, layers["o1"].clamp(0, 1), clean
        )


def _initialise(model: nn.Module, config: RestorerTrainConfig) -> None:
    """Load ``config.init``'s weights into ``model`` (same variant and kwargs required)."""
    if config.init is None:
        return
    if config.init.startswith("pretrained:"):
        name = config.init.removeprefix("pretrained:")
        if name != config.model:
            raise ValueError(f"init: {config.init!r} holds {name!r} weights, not {config.model!r}")
        load_pretrained(model, name)
        return
    state = load_checkpoint(config.init)
    if state.get("model") != config.model:
        raise ValueError(
            f"init: {config.init!r} holds a {state.get('model')!r} model, not {config.model!r}"
        )
    model.load_state_dict(state["state_dict"])


def _maybe_resume(config, model, optimizer, scheduler, dist, scaler=None) -> int:
    state = resume_state(config.resume, config.out, dist.device)
    if state is None:
        return 0
    if state.get("model") != config.model:
        raise ValueError(
            f"resume: the checkpoint holds a {state.get('model')!r} model, not {config.model!r}"
        )
    return restore_training(state, model, optimizer, scheduler, config.seed, dist.rank, scaler)


@torch.no_grad()
def _save_figure(model: nn.Module, held_out: dict[str, Tensor], path: Path, rows: int = 3) -> None:
    """Columns: rainy | layer 1 | layer 2 (the output) | clean."""
    was_training = model.training
    model.eval()
    rainy = held_out["output"][:rows]
    stages = forward_stages(model, rainy)
    model.train(was_training)
    write_grid(
        path, [rainy, stages.get("om", stages["of"]), stages["of"], held_out["clean"][:rows]]
    )
