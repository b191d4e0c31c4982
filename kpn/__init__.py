"""kpn: per-pixel kernel prediction networks (KPN, DLKPN) that restore rainy images.

Examples:
    >>> from kpn import create_model
    >>> model = create_model("dlkpn_s")
"""

from kpn.zoo import MODELS, create_model, list_models, load_restorer, recipe  # isort: split

from kpn.baselines import DRSformer, PReNet  # registers the baselines
from kpn.benchmark import evaluate
from kpn.filtering import pixel_filter, pixel_filter_dilations
from kpn.models import DLKPN, KPN, RainGate  # registers KPN and DLKPN
from kpn.pairs import PairedImages
from kpn.recipes import Recipe

__all__ = [
    "DLKPN",
    "KPN",
    "MODELS",
    "DRSformer",
    "PReNet",
    "PairedImages",
    "RainGate",
    "Recipe",
    "create_model",
    "evaluate",
    "list_models",
    "load_restorer",
    "pixel_filter",
    "pixel_filter_dilations",
    "recipe",
]
