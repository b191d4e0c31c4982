"""The paper's comparison restorers (Table 1): the PReNet family and DRSformer."""

from kpn.baselines.drsformer import DRSformer
from kpn.baselines.prenet import PReNet, from_official

__all__ = ["DRSformer", "PReNet", "from_official"]
