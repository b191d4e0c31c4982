"""Water on the glass over a clip: drops that land, stay, slide down and are wiped away.

A clip's drops are drawn once (`sample_lens_drops`, the most a frame can hold), each with an
arrival time spread over the clip: a drop is on the glass from its arrival until a wiper
sweeps it off. Meanwhile it slides down under gravity, the larger the faster (``slide`` px/s
for a drop of `SLIDE_RADIUS` px, in proportion to its radius), and sideways when the car
drives (``airflow`` px/s at 100 km/h, in proportion to the speed). Frame t of a clip shows the
drops that arrived before t and after the last wipe, where they have slid to by then.

Examples:
    >>> import torch
    >>> from rainaug.lens.sampling import sample_lens_drops
    >>> drops = sample_lens_drops(1, 48, 160, count=(6, 6))
    >>> arrival = torch.zeros(1, 6)  # all on the glass from the start
    >>> later = drops_at(drops, arrival, 0.5, slide=20.0)
    >>> bool((later.y >= drops.y).all())  # slid down
    True
"""

from __future__ import annotations

import math
from dataclasses import replace

from torch import Tensor

from rainaug.lens.params import LensDropParams

__all__ = ["SLIDE_RADIUS", "drops_at"]

SLIDE_RADIUS = 20.0  # px: the drop whose speed ``slide`` is


def drops_at(
    drops: LensDropParams,
    arrival: Tensor,
    time: float,
    *,
    slide: float = 20.0,
    airflow: float = 0.0,
    speed_kmh: float = 0.0,
    wiper_period: float | None = None,
) -> LensDropParams:
    """The drops on the glass at ``time`` s: arrived, not yet wiped, slid to where they are.

    Args:
        drops: the clip's drops at their landing places (`sample_lens_drops`).
        arrival: ``(B, K)`` seconds: when each drop lands.
        time: seconds since the clip's start.
        slide: px/s a drop of `SLIDE_RADIUS` px slides down (larger drops faster).
        airflow: px/s drops are blown sideways at 100 km/h (+ right; in proportion to speed).
        speed_kmh: the car's speed.
        wiper_period: seconds between wiper sweeps (None: no wiper); a sweep at every
            multiple of it clears the drops that landed before it.
    """
    if not (math.isfinite(time) and time >= 0):
        raise ValueError(f"time: expected seconds >= 0, got {time!r}")
    if wiper_period is not None and not (wiper_period > 0 and math.isfinite(wiper_period)):
        raise ValueError(f"wiper_period: expected seconds > 0 or None, got {wiper_period!r}")
    if arrival.shape != drops.x.shape:
        raise ValueError(f"arrival: expected {tuple(drops.x.shape)}, got {tuple(arrival.shape)}")
    last_wipe = 0.0 if wiper_period is None else math.floor(time / wiper_period) * wiper_period
    on_glass = (arrival <= time) & (arrival >= last_wipe)  # landed, and since the last sweep
    since = (time - arrival).clamp(min=0)
    size = drops.radius / SLIDE_RADIUS
    y = drops.y + slide * size * since
    x = drops.x + airflow * (speed_kmh / 100.0) * since
    return replace(drops, x=x, y=y, radius=drops.radius * on_glass)
