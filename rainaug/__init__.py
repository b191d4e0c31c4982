"""rainaug: RCFLane rainy-image synthesis as batched, differentiable torch ops.

>>> from rainaug import RCFLaneAug
>>> rainy = RCFLaneAug.from_preset("rainkitti")(torch.rand(2, 3, 64, 128))
"""

from rainaug import functional
from rainaug.augmentation import RCFLaneAug
from rainaug.params import PRESETS, RCFLaneParams

__all__ = ["PRESETS", "RCFLaneAug", "RCFLaneParams", "functional"]
