"""Training recipes: each restorer is trained with its authors' loss and optimiser.

Each registered model names its recipe (``@register_model(recipe="efderain")``) and `recipe`
looks it up; the trainer reads it instead of branching on the model's type. The learning-rate
*schedule* is the trainer's own (cosine over the run) for every row, so the rows of a comparison
differ only where their papers do.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import Tensor

from kpn.metrics import ssim
from kpn.models.zoo import MODELS
from kpn.training.losses import dlkpn_loss, restoration_loss, weighted_l1

# (stages, clean, layer-1 target or None, per-pixel weight or None) -> scalar loss; stages holds
# "of" and maybe "om".
StageLoss = Callable[[dict[str, Tensor], Tensor, Tensor | None, Tensor | None], Tensor]


@dataclass(frozen=True)
class Recipe:
    """A loss, an optimiser class with its options, and the default learning rate."""

    loss: StageLoss
    optimizer: type[torch.optim.Optimizer]
    lr: float
    options: dict[str, Any] = field(default_factory=dict)

    def build_optimizer(
        self, params: Iterable, lr: float | None = None, **extra: Any
    ) -> torch.optim.Optimizer:
        """The optimiser over ``params`` (``lr=None``: the recipe's rate)."""
        return self.optimizer(params, lr=self.lr if lr is None else lr, **self.options, **extra)


def _efderain(stages, clean, _target, weight) -> Tensor:
    return restoration_loss(stages["of"], clean, weight)


def _negative_ssim(stages, clean, _target, weight) -> Tensor:
    if weight is not None:
        raise ValueError("streak_weight: PReNet's loss (-SSIM) has no per-pixel weight")
    return -ssim(stages["of"], clean, validate=False)  # PReNet: -SSIM of the final stage


def _l1(stages, clean, _target, weight) -> Tensor:
    return weighted_l1(stages["of"], clean, weight)


# EfDeRain: Adam (0.5, 0.999), lr 2e-4, L1 + 0.2 (1 - SSIM); DLKPN adds the stage term.
EFDERAIN = Recipe(_efderain, torch.optim.Adam, 2e-4, {"betas": (0.5, 0.999)})
DLKPN = Recipe(dlkpn_loss, torch.optim.Adam, 2e-4, {"betas": (0.5, 0.999)})
# PReNet (train_PReNet.py): Adam lr 1e-3, loss -SSIM.
PRENET = Recipe(_negative_ssim, torch.optim.Adam, 1e-3)
# DRSformer (Options/Deraining.yml): AdamW lr 3e-4, weight decay 1e-4, betas (0.9, 0.999), L1.
DRSFORMER = Recipe(_l1, torch.optim.AdamW, 3e-4, {"betas": (0.9, 0.999), "weight_decay": 1e-4})

RECIPES = {"efderain": EFDERAIN, "dlkpn": DLKPN, "prenet": PRENET, "drsformer": DRSFORMER}


def recipe(name: str) -> Recipe:
    """How the registered restorer ``name`` is trained: its authors' loss, optimiser and rate.

    Examples:
        >>> recipe("prenet").lr
        0.001
    """
    return RECIPES[MODELS.info(name)["recipe"]]
