"""How restorers are scored: the held-out protocol, paired benchmarks, timing, tables.

``protocol`` (fixed held-out scenes and rain, SSIM/PSNR), ``benchmark`` (`evaluate` over a
paired set, as ``kpn evaluate``), ``timing`` (ms per image), ``tables`` (the paper's columns).
"""

from kpn.evaluation.benchmark import evaluate
from kpn.evaluation.protocol import held_out_rain, held_out_scenes, quality, streak_mask
from kpn.evaluation.timing import best_ms, ms_per_image

__all__ = [
    "best_ms",
    "evaluate",
    "held_out_rain",
    "held_out_scenes",
    "ms_per_image",
    "quality",
    "streak_mask",
]
