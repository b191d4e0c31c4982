"""The restorers' data: paired benchmarks, the trainer's clean sources and rain, textures.

``pairs`` (`PairedImages`: the deraining benchmarks' folder layouts), ``sources`` (procedural
scenes, dead leaves and image folders as clean training images), ``rain`` (the trainer's rain
mix, `TrainingRain`), ``textures`` (procedural noise and dead-leaves images).
"""

from kpn.data.pairs import PairedImages
from kpn.data.rain import TrainingRain, parse_rain, rain_names
from kpn.data.sources import ImageFolderCrops, clean_batches
from kpn.data.textures import DeadLeaves

__all__ = [
    "DeadLeaves",
    "ImageFolderCrops",
    "PairedImages",
    "TrainingRain",
    "clean_batches",
    "parse_rain",
    "rain_names",
]
