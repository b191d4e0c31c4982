"""Training restorers: the trainer (`train`, `RestorerTrainConfig`), its losses and the recipes.

Each registered model names its recipe (its authors' loss, optimiser and learning rate,
`recipe`); the trainer itself is a `kpn.engine` task, shared machinery with the depth trainer.
"""

from kpn.training.losses import dlkpn_loss, restoration_loss, weighted_l1
from kpn.training.recipes import RECIPES, Recipe, recipe
from kpn.training.trainer import RestorerTrainConfig, train

__all__ = [
    "RECIPES",
    "Recipe",
    "RestorerTrainConfig",
    "dlkpn_loss",
    "recipe",
    "restoration_loss",
    "train",
    "weighted_l1",
]
