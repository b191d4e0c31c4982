"""The restorers: KPN and DLKPN (`kpn.models.kpn`), the paper's baselines, and their zoo.

Importing the package registers every variant (each module registers its own).

Examples:
    >>> from kpn.models import DLKPN, create_model
    >>> isinstance(create_model("dlkpn_t"), DLKPN)
    True
"""

from kpn.models.drsformer import DRSformer
from kpn.models.kpn import DLKPN, KPN, RainGate
from kpn.models.prenet import PReNet, from_official
from kpn.models.zoo import MODELS, create_model, list_models, load_restorer, register_model

__all__ = [
    "DLKPN",
    "KPN",
    "MODELS",
    "DRSformer",
    "PReNet",
    "RainGate",
    "create_model",
    "from_official",
    "list_models",
    "load_restorer",
    "register_model",
]
