"""kpn: per-pixel kernel prediction networks (KPN, DLKPN) that restore rainy images.

>>> from kpn import create_model
>>> model = create_model("dlkpn_s")
"""

from torch import nn

from kpn import recipes
from kpn.baselines import DRSformer, PReNet
from kpn.engine import Registry
from kpn.filtering import pixel_filter, pixel_filter_dilations
from kpn.models import DLKPN, KPN, RainGate
from kpn.pretrained import card, load_pretrained
from kpn.recipes import Recipe

MODELS = Registry("kpn")

# name: (class, kwargs, training recipe). kpn_efderain has EfDeRain's widths (about 27M
# parameters); the PReNet family and DRSformer are the paper's Table 1 comparisons.
_VARIANTS = {
    "kpn_t": (KPN, {"widths": (16, 32, 64, 128, 128)}, recipes.EFDERAIN),  # tiny: CPU runs
    "kpn_s": (KPN, {"widths": (32, 64, 128, 256, 256)}, recipes.EFDERAIN),
    "kpn_efderain": (KPN, {"widths": (64, 128, 256, 512, 512)}, recipes.EFDERAIN),
    "dlkpn_t": (
        DLKPN,
        {"widths": (16, 32, 64, 128, 128), "light_widths": (8, 8, 16, 32, 32)},
        recipes.DLKPN,
    ),
    "dlkpn_s": (
        DLKPN,
        {"widths": (32, 64, 128, 256, 256), "light_widths": (8, 16, 32, 64, 64)},
        recipes.DLKPN,
    ),
    "dlkpn_base": (
        DLKPN,
        {"widths": (64, 128, 256, 512, 512), "light_widths": (8, 16, 32, 64, 64)},
        recipes.DLKPN,
    ),
    "prenet": (PReNet, {}, recipes.PRENET),
    "prn": (PReNet, {"recurrent": False}, recipes.PRENET),
    "prenet_r": (PReNet, {"shared_blocks": True}, recipes.PRENET),
    "prn_r": (PReNet, {"recurrent": False, "shared_blocks": True}, recipes.PRENET),
    "drsformer": (DRSformer, {}, recipes.DRSFORMER),
    "drsformer_t": (  # narrow and shallow, for CPU runs
        DRSformer,
        {"dim": 16, "blocks": (1, 1, 1, 2), "heads": (1, 1, 2, 2)},
        recipes.DRSFORMER,
    ),
}


def _register(name: str, cls: type[nn.Module], defaults: dict, recipe: Recipe) -> None:
    MODELS.register(name, recipe=recipe)(lambda **kwargs: cls(**(defaults | kwargs)))


for _name, (_cls, _defaults, _recipe) in _VARIANTS.items():
    _register(_name, _cls, _defaults, _recipe)


def recipe(name: str) -> Recipe:
    """How ``name`` is trained: its authors' loss, optimiser and learning rate.

    Example:
        >>> recipe("prenet").lr
        0.001
    """
    return MODELS.info(name)["recipe"]


def create_model(name: str, pretrained: bool = False, **kwargs) -> nn.Module:
    """Build a registered restorer by name (see :func:`list_models`).

    ``pretrained=True`` loads the weights shipped in the repository (``kpn/weights``, SHA-256
    checked; :func:`kpn.pretrained.available` lists them) and returns the model in eval mode;
    a variant without weights raises ``ValueError``.

    Example:
        >>> type(create_model("kpn_s")).__name__
        'KPN'
        >>> create_model("dlkpn_t", pretrained=True).training
        False
    """
    if not pretrained:
        return MODELS.create(name, **kwargs)
    shipped = card(name)  # raises for a variant without weights
    model = MODELS.create(name, **(shipped.get("model_kwargs", {}) | kwargs))
    return load_pretrained(model, name).eval()


def list_models() -> list[str]:
    """Names of the registered restorers."""
    return MODELS.names()


__all__ = [
    "DLKPN",
    "KPN",
    "MODELS",
    "DRSformer",
    "PReNet",
    "RainGate",
    "Recipe",
    "create_model",
    "list_models",
    "pixel_filter",
    "pixel_filter_dilations",
    "recipe",
]
