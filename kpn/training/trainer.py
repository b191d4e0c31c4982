"""Restorer training on rain synthesised on the fly: clean batches -> device -> RCFLaneAug -> KPN.

One function, `train`, runs single-process or under torchrun unchanged; rank 0 evaluates
on a fixed held-out set (fixed scenes, fixed rain seeds), logs, draws figures and saves.
``examples/train_restorer.py`` is its command line.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from kornia.augmentation import ColorJitter
from torch import Tensor, nn
from torch.optim.lr_scheduler import CosineAnnealingLR

from kpn.data.pairs import PairedImages
from kpn.data.rain import TrainingRain, with_given_pairs
from kpn.data.sources import ImageFolderCrops, Sources, clean_batches, source_factory, split_share
from kpn.engine import (
    Distributed,
    fused_optimizer_options,
    load_checkpoint,
    unwrapped,
)
from kpn.engine.skeleton import Task, TrainConfig, fit
from kpn.engine.viz import write_grid
from kpn.evaluation.protocol import HELD_OUT_RAIN_SEED, held_out_mixed_rain, held_out_scenes
from kpn.hub.cards import card, card_source, pretrained_state, without_absent_gate
from kpn.metrics import psnr, ssim
from kpn.models.kpn import DLKPN
from kpn.models.zoo import create_model, load_restorer
from kpn.training.losses import restoration_loss
from kpn.training.recipes import recipe

# kornia ColorJitter ranges at color_jitter=1: brightness, contrast, saturation factors, hue shift.
CLEAN_JITTER = {"brightness": 0.25, "contrast": 0.5, "saturation": 0.7, "hue": 0.05}


@dataclass
class RestorerTrainConfig(TrainConfig):
    """Everything a restorer run needs (the shared fields: `kpn.engine.TrainConfig`).

    ``lr=None`` takes the model's recipe (``kpn.recipe(model).lr``); ``init`` is a checkpoint
    path or ``"pretrained:NAME"``.
    """

    model: str = "dlkpn_s"
    model_kwargs: dict[str, Any] = field(default_factory=dict)  # e.g. {"affine": False}
    # "deadleaves" (built in), "folder:PATH", a source passed to train() (the examples pass
    # "scenes": depth.data.LaneScenes), or several by weight: "3*scenes+deadleaves"
    data: str = "deadleaves"
    # An RCFLane preset or mixture, a Photoshop style, or several by weight (kpn.data.rain)
    rain: str = "rainkitti"
    # Held-out set: None (the first data source, rained with ``rain``) or "pairs:PATH" (the
    # first ``eval_size`` pairs of a benchmark, cropped to ``crop``)
    eval_data: str | None = None
    crop: tuple[int, int] = (128, 256)
    stage_targets: bool = False  # supervise DLKPN's layer 1 with RCFLane's o1 (rain only)
    # Share of training images left clean: the restorer learns to leave clean input alone, which
    # is what makes DLKPN's adaptive severity (how much layer 1 changes the image) meaningful.
    clean_fraction: float = 0.1
    # Strength (0: off, 1: the full ranges of CLEAN_JITTER) of a random colour jitter of every
    # clean image before the rain; the jittered image is the target. Real photographs are often
    # warmer, flatter or greyer than the scenes: without it, layer 1 takes such clean photos for
    # fog and "dehazes" them.
    color_jitter: float = 0.0
    # Jitter only the samples the rain leaves clean. A darker rainy frame is then always the
    # rain's darkening, never a jittered exposure, so layer 1 can learn to undo it, while
    # clean input of any colour still learns to pass unchanged.
    jitter_kept_only: bool = False
    # Extra weight of rain-streak pixels in the final stage's L1: each pixel counts
    # 1 + streak_weight * R, with R RCFLane's streak matte in [0, 1] (0 on clean samples), so
    # that the streaks, a small share of the image, carry more of the loss.
    streak_weight: float = 0.0
    # Weight of the rain gate's classification loss (binary cross-entropy of DLKPN(gate=True)'s
    # logit against "this sample was rained"), added to the recipe's loss. None: 1 for a model
    # with a gate (trained by the restoration loss alone, a fresh gate learns to shut and the
    # output stays the input), 0 for one without.
    gate_weight: float | None = None
    # Train only the gate: the restorer keeps the weights it was built with (``init``), so a
    # gate can be fitted to shipped weights without changing what they restore.
    gate_only: bool = False
    # Train only these parts (names of the model's top-level modules, e.g. ("layer2",)); the
    # others keep ``init``'s weights and are frozen. Empty: everything (``gate_only``: the gate).
    train_only: tuple[str, ...] = ()
    # Load only the ``init`` tensors whose names and shapes fit the model, e.g. to give DLKPN a
    # new layer 2 behind trained layer 1; the rest keep their fresh start (the log names them).
    # Every frozen part (``train_only``) must still come from ``init`` in full.
    init_matching: bool = False
    # Distillation: a trained restorer (checkpoint, card or "pretrained:NAME") whose eval-mode
    # output on the same rainy batch is a second target: ``teacher_weight`` times the
    # restoration loss (L1 + 0.2 (1 - SSIM)) to it is added to the recipe's loss. A small model
    # learns a target it can reach beside the truth, e.g. a lean layer 2 from the plain one.
    teacher: str | None = None
    teacher_weight: float = 0.5
    out: str = "runs/restorer"

    def __post_init__(self) -> None:
        """The shared checks, then the crop."""
        super().__post_init__()
        crop = tuple(self.crop)
        if (
            len(crop) != 2
            or any(isinstance(v, bool) or not isinstance(v, int) for v in crop)
            or min(crop) < 16
        ):
            raise ValueError(f"crop (--crop): expected HxW of at least 16x16, got {self.crop!r}")

    @classmethod
    def quick(cls, **overrides: Any) -> RestorerTrainConfig:
        """A CPU run of about two minutes."""
        base = {"model": "dlkpn_t", "crop": (64, 160), "steps": 400, "batch": 4, "eval_every": 200}
        return cls(**(base | {"ckpt_every": 200, "eval_size": 8} | overrides))


def held_out_set(
    config: RestorerTrainConfig, device: torch.device, sources: Sources = None
) -> dict[str, Tensor]:
    """Fixed clean images of the first data source, their fixed rain and RCFLane's layers.

    With ``eval_data="pairs:PATH"``: fixed crops of a benchmark's first pairs, their own rain.
    """
    if config.eval_data is not None:
        return _held_out_pairs(config, device)
    first = split_share(config.data.split("+")[0])[0]
    if first.startswith("folder:"):
        dataset = ImageFolderCrops(first.removeprefix("folder:"), tuple(config.crop))
        with torch.random.fork_rng(devices=[]):  # fixed crops; the training RNG is left alone
            torch.manual_seed(HELD_OUT_RAIN_SEED)
            clean = torch.stack([dataset[i % len(dataset)] for i in range(config.eval_size)])
        clean = clean.to(device)
    else:
        factory = source_factory(first, sources)
        size, count = tuple(config.crop), config.eval_size
        clean = held_out_scenes(factory, count, size, config.seed, device)[0]
    return held_out_mixed_rain(clean, config.rain) | {"clean": clean}


def _held_out_pairs(config: RestorerTrainConfig, device: torch.device) -> dict[str, Tensor]:
    if not config.eval_data.startswith("pairs:"):
        raise ValueError(f"eval_data: expected 'pairs:PATH' or None, got {config.eval_data!r}")
    pairs = PairedImages(config.eval_data.removeprefix("pairs:"), crop=tuple(config.crop))
    with torch.random.fork_rng(devices=[]):  # fixed crops; the training RNG is left alone
        torch.manual_seed(HELD_OUT_RAIN_SEED)
        items = [pairs[i % len(pairs)] for i in range(config.eval_size)]
    rainy, clean = (torch.stack(images).to(device) for images in zip(*items, strict=True))
    return {"output": rainy, "clean": clean, "o1": rainy}


def forward_stages(model, rainy: Tensor, dual: bool | None = None) -> dict[str, Tensor]:
    """``{"om", "of"}`` for a DLKPN, ``{"of"}`` for a single-layer restorer.

    ``model`` is a module or a callable standing for one (the trainer's forward); ``dual`` says
    whether it is a DLKPN when that cannot be read from ``model`` itself.
    """
    if dual is None:
        dual = isinstance(unwrapped(model), DLKPN)
    if dual:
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
            if name in ("om", "of", "gate_logit"):
                outputs.setdefault(name, []).append(value)
    results = {"psnr_rainy": float(psnr(rainy, clean)), "ssim_rainy": float(ssim(rainy, clean))}
    if "gate_logit" in outputs:  # the gate's mean probability on rained and on clean input
        gate = unwrapped(model).gate
        results["gate_rainy"] = float(torch.sigmoid(torch.cat(outputs.pop("gate_logit"))).mean())
        results["gate_clean"] = float(torch.sigmoid(gate(clean)).mean())
    model.train(was_training)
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
    e.g. ``depth.data.LaneScenes``; a mapping of such factories names more sources
    (``{"scenes": LaneScenes}`` for ``data="3*scenes+deadleaves"``). The default config needs
    none: dead-leaves images are built in.
    """
    return fit(config, RestorerTask(config, scene_factory))


class RestorerTask(Task):
    """Clean batches -> rain on the device -> the restorer -> its recipe's loss."""

    def __init__(self, config: RestorerTrainConfig, sources: Sources = None) -> None:
        if config.streak_weight < 0:
            raise ValueError(f"streak_weight: expected >= 0, got {config.streak_weight}")
        if config.gate_weight is not None and config.gate_weight < 0:
            raise ValueError(f"gate_weight: expected >= 0, got {config.gate_weight}")
        if config.gate_only and config.train_only:
            raise ValueError(f"gate_only and train_only={config.train_only}: give one of them")
        if config.teacher_weight < 0:
            raise ValueError(f"teacher_weight: expected >= 0, got {config.teacher_weight}")
        self.config, self.sources = config, sources
        self.recipe = recipe(config.model)
        self.label = f"train {config.model}"

    def build(self, dist: Distributed) -> nn.Module:
        """The restorer (``init``'s weights if given), its data, rain and held-out set."""
        config = self.config
        model = create_model(config.model, **config.model_kwargs)
        fresh = _initialise(model, config)
        gated = getattr(model, "gate", None) is not None
        self.gate_weight = float(gated) if config.gate_weight is None else config.gate_weight
        if (self.gate_weight > 0 or config.gate_only) and not gated:
            raise ValueError(
                f"gate_weight/gate_only: {config.model} has no rain gate; pass "
                'model_kwargs {"gate": true} (DLKPN only)'
            )
        _freeze_all_but(model, ("gate",) if config.gate_only else config.train_only, fresh)
        self.batches = clean_batches(config, dist, self.sources)
        self.rain = TrainingRain(config.rain, p=1 - config.clean_fraction).to(dist.device)
        self.jitter = clean_jitter(config.color_jitter)
        self.held_out = held_out_set(config, dist.device, self.sources) if dist.is_main else None
        self.dual = isinstance(model, DLKPN)
        self.teacher = None
        if config.teacher is not None:  # frozen, eval mode: its output is what inference gives
            self.teacher = load_restorer(config.teacher, dist.device).requires_grad_(False)
        return model.to(dist.device)

    def optimizers(self, model: nn.Module, dist: Distributed):
        """The recipe's optimiser; cosine decay to 1 % of the learning rate."""
        lr = self.recipe.lr if self.config.lr is None else self.config.lr
        options = fused_optimizer_options(dist.device)
        trained = [p for p in model.parameters() if p.requires_grad]  # gate_only: the gate's
        optimizer = self.recipe.build_optimizer(trained, lr, **options)
        steps = self.config.steps
        return optimizer, CosineAnnealingLR(optimizer, steps, eta_min=lr / 100)

    def loss(self, step: int, forward) -> Tensor:
        """The recipe's loss on this step's batch, rained on the device."""
        batch = self.batches.get(step)
        clean, config = batch[0], self.config
        jitter_kept = self.jitter if config.jitter_kept_only else None
        if self.jitter is not None and jitter_kept is None:
            with torch.no_grad():
                clean = self.jitter(clean)
        with_layers = config.stage_targets or config.streak_weight > 0 or self.gate_weight > 0
        rainy, clean, layers = self.rain(clean, with_layers, jitter_kept)
        if len(batch) == 3:  # pairs: data: their own rain over the synthetic
            rainy, clean, layers = with_given_pairs(batch, rainy, clean, layers)
        stages = forward_stages(forward, rainy, dual=self.dual)
        layer1_target = layers["o1"] if config.stage_targets else None
        weight = 1 + config.streak_weight * layers["rain"] if config.streak_weight > 0 else None
        images = {k: v for k, v in stages.items() if k in ("om", "of")}
        loss = self.recipe.loss(images, clean, layer1_target, weight)
        if self.gate_weight > 0:
            label = layers["rained"].to(stages["gate_logit"].dtype)
            gate_loss = F.binary_cross_entropy_with_logits(stages["gate_logit"], label)
            loss = loss + self.gate_weight * gate_loss
        if self.teacher is not None:
            with torch.no_grad():
                taught = self.teacher(rainy)
            loss = loss + config.teacher_weight * restoration_loss(stages["of"], taught)
        return loss

    def evaluate(self, step: int, model: nn.Module) -> dict[str, float]:
        """Held-out PSNR/SSIM of every stage; the figure of the first scenes."""
        figure = Path(self.config.out) / f"restored_step{step:06d}.png"
        _save_figure(model, self.held_out, figure)
        return evaluate(model, self.held_out, self.config.batch)


def clean_jitter(strength: float) -> nn.Module | None:
    """Colour jitter (kornia ``ColorJitter``) of ``strength`` times `CLEAN_JITTER`, or None.

    Examples:
        >>> clean_jitter(0.0) is None
        True
        >>> clean_jitter(0.5)(torch.rand(2, 3, 8, 8)).shape
        torch.Size([2, 3, 8, 8])
    """
    if not 0.0 <= strength <= 1.0:
        raise ValueError(f"color_jitter: expected a strength in [0, 1], got {strength}")
    if strength == 0.0:
        return None
    ranges = {name: value * strength for name, value in CLEAN_JITTER.items()}
    return ColorJitter(**ranges, p=1.0)


def _initialise(model: nn.Module, config: RestorerTrainConfig) -> list[str]:
    """Load ``config.init``'s weights into ``model``; the names of the tensors left fresh.

    The same variant and kwargs are required, unless ``init_matching`` (then whatever fits).

    A model with a rain gate may start from weights without one: its gate keeps its fresh
    initialisation (``gate_only`` then fits a gate to shipped weights). A model without a gate
    leaves out the gate of weights that have one (the shipped dlkpn_t's).
    """
    if config.init is None:
        return list(model.state_dict())
    source = card_source(config.init)
    if source is not None:  # shipped weights or another card
        name, folder = source
        held = card(name, folder).get("model")
        if held != config.model:
            raise ValueError(f"init: {config.init!r} holds {held!r} weights, not {config.model!r}")
        state = pretrained_state(name, folder)
    else:
        loaded = load_checkpoint(config.init)
        if loaded.get("model") != config.model:
            raise ValueError(
                f"init: {config.init!r} holds a {loaded.get('model')!r} model, not {config.model!r}"
            )
        state = loaded["state_dict"]
    state, reference = without_absent_gate(model, state), model.state_dict()
    if config.init_matching:
        fits = {k: v for k, v in state.items() if k in reference and v.shape == reference[k].shape}
        fresh, unused = sorted(set(reference) - set(fits)), sorted(set(state) - set(fits))
        print(f"init: {len(fits)} tensors loaded; fresh: {fresh}; not used: {unused}")
        model.load_state_dict(fits | {k: reference[k] for k in fresh})
        return fresh
    state = {k: v.to(reference[k].dtype) if k in reference else v for k, v in state.items()}
    missing, unexpected = model.load_state_dict(state, strict=False)
    if unexpected or any(not key.startswith("gate.") for key in missing):
        model.load_state_dict(state)  # raises, naming every key that does not fit
    return missing


def _freeze_all_but(model: nn.Module, parts: tuple[str, ...], fresh: list[str]) -> None:
    """Train only the top-level modules ``parts`` (all if empty); frozen ones must be loaded."""
    if not parts:
        return
    children = dict(model.named_children())
    unknown = [part for part in parts if part not in children]
    if unknown:
        raise ValueError(
            f"train_only: {unknown} are not parts of the model; it has {list(children)}"
        )
    model.requires_grad_(False)
    for part in parts:
        children[part].requires_grad_(True)
    frozen_fresh = [k for k in fresh if k.split(".")[0] not in parts]
    if frozen_fresh:
        raise ValueError(
            f"train_only/gate_only: frozen parts not loaded from init (training only {parts}): "
            f"{frozen_fresh}"
        )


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
