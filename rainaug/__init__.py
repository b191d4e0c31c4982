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

from rainaug.core.commands import quiet_interrupt

with quiet_interrupt():  # the console scripts: a Ctrl-C while torch imports ends in one line
    from rainaug import adversarial, fit, functional, grammar, lens, photoshop, physics
    from rainaug.conditions import RainyConditions
    from rainaug.core.kitti import REFERENCE_WIDTH
    from rainaug.grammar import parse_rain
    from rainaug.lens import LensDropParams, LensDropsAug, lens_drops, sample_lens_drops
    from rainaug.photoshop import PhotoshopRainAug
    from rainaug.physical import (
        Camera,
        PhysicalRainAug,
        PhysicalRainParams,
        physical_rain,
        sample_physical,
    )
    from rainaug.physical.rainfall import RAIN_CLASSES
    from rainaug.rcflane import (
        MIXTURES,
        PRESETS,
        RainComponent,
        RCFLaneAug,
        RCFLaneParams,
        StreakBounds,
        preset_names,
        sample_preset,
    )

__all__ = [
    "MIXTURES",
    "PRESETS",
    "RAIN_CLASSES",
    "REFERENCE_WIDTH",
    "Camera",
    "LensDropParams",
    "LensDropsAug",
    "PhotoshopRainAug",
    "PhysicalRainAug",
    "PhysicalRainParams",
    "RCFLaneAug",
    "RCFLaneParams",
    "RainComponent",
    "RainyConditions",
    "StreakBounds",
    "adversarial",
    "fit",
    "functional",
    "grammar",
    "lens",
    "lens_drops",
    "parse_rain",
    "photoshop",
    "physical_rain",
    "physics",
    "preset_names",
    "sample_lens_drops",
    "sample_physical",
    "sample_preset",
]
