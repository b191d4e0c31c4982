"""Physical rain in the scene, in mm/h, from a depth map: the laws, the camera, the drops.

Parts: ``rainfall`` (the laws), ``camera`` (`Camera`), ``params`` (`PhysicalRainParams` and what
each field accepts), ``sampling`` (draws), ``render`` (`physical_rain`), ``light`` (the light
from the image), ``grain`` (the far rain), ``wet`` (the wet road), ``spray``, ``volume`` and
``views`` (one field of drops for a rig and a clip), ``augmentation`` (`PhysicalRainAug`).
Public as `rainaug.physics`.
"""

from rainaug.physical.augmentation import PhysicalRainAug
from rainaug.physical.camera import Camera
from rainaug.physical.params import PhysicalRainParams
from rainaug.physical.render import physical_rain
from rainaug.physical.sampling import sample_physical

__all__ = ["Camera", "PhysicalRainAug", "PhysicalRainParams", "physical_rain", "sample_physical"]
