"""Water on the lens: refracting drops on the glass that show the scene upside down.

Parts: ``params`` (`LensDropParams`), ``sampling`` (`sample_lens_drops`), ``functional``
(`lens_drops`), ``optics`` (`lens_optics`: sizes from the optics), ``augmentation``
(`LensDropsAug`).
"""

from rainaug.lens.augmentation import LensDropsAug
from rainaug.lens.functional import lens_drops
from rainaug.lens.optics import glass_defocus, lens_optics
from rainaug.lens.params import LensDropParams
from rainaug.lens.sampling import sample_lens_drops

__all__ = [
    "LensDropParams",
    "LensDropsAug",
    "glass_defocus",
    "lens_drops",
    "lens_optics",
    "sample_lens_drops",
]
