"""rainaug: rainy-image synthesis as batched, differentiable torch ops.

RCFLane (the paper's 2D rain, `RCFLaneAug`) and physically based rain in the scene from a depth
map, in mm/h (`PhysicalRainAug`, `rainaug.physics`).

Examples:
    >>> import torch
    >>> from rainaug import PhysicalRainAug, RCFLaneAug
    >>> rainy = RCFLaneAug.from_preset("rainkitti")(torch.rand(2, 3, 64, 128))
    >>> depth = torch.full((2, 1, 64, 128), 12.0)
    >>> rainy = PhysicalRainAug(rain_rate=25.0)(torch.rand(2, 3, 64, 128), depth=depth)
"""

from rainaug import adversarial, fit, functional, physics
from rainaug.augmentation import RCFLaneAug
from rainaug.camera import Camera
from rainaug.lens import LensDropParams, LensDropsAug, lens_drops, sample_lens_drops
from rainaug.params import RCFLaneParams, StreakBounds
from rainaug.physical_augmentation import PhysicalRainAug
from rainaug.physics import RAIN_CLASSES, PhysicalRainParams, physical_rain, sample_physical
from rainaug.presets import MIXTURES, PRESETS, REFERENCE_WIDTH, RainComponent, preset_names
from rainaug.sampling import sample_preset

__all__ = [
    "MIXTURES",
    "PRESETS",
    "RAIN_CLASSES",
    "REFERENCE_WIDTH",
    "Camera",
    "LensDropParams",
    "LensDropsAug",
    "PhysicalRainAug",
    "PhysicalRainParams",
    "RCFLaneAug",
    "RCFLaneParams",
    "RainComponent",
    "StreakBounds",
    "adversarial",
    "fit",
    "functional",
    "lens_drops",
    "physical_rain",
    "physics",
    "preset_names",
    "sample_lens_drops",
    "sample_physical",
    "sample_preset",
]
