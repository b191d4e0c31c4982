"""rainaug: RCFLane rainy-image synthesis as batched, differentiable torch ops.

>>> import torch
>>> from rainaug import RCFLaneAug
>>> rainy = RCFLaneAug.from_preset("rainkitti")(torch.rand(2, 3, 64, 128))
"""

from rainaug import functional
from rainaug.augmentation import RCFLaneAug
from rainaug.params import (
    MIXTURES,
    PRESETS,
    REFERENCE_WIDTH,
    RainComponent,
    RCFLaneParams,
    StreakBounds,
    preset_names,
    sample_preset,
)

__all__ = [
    "MIXTURES",
    "PRESETS",
    "REFERENCE_WIDTH",
    "RCFLaneAug",
    "RCFLaneParams",
    "RainComponent",
    "StreakBounds",
    "functional",
    "preset_names",
    "sample_preset",
]
