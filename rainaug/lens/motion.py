"""Water on the glass over a clip: drops that land, stay, slide, grow, merge and are wiped.

A clip's drops are drawn once (`sample_lens_drops`, the most a frame can hold), each with an
arrival time spread over the clip: a drop is on the glass from its arrival until a wiper
sweeps it off. Meanwhile it slides down under gravity, the larger the faster (``slide`` px/s
for a drop of `SLIDE_RADIUS` px, in proportion to its radius), and sideways when the car
drives (``airflow`` px/s at 100 km/h, in proportion to the speed). Frame t of a clip shows the
drops that arrived before t and after the last wipe, where they have slid to by then.

`drops_over` steps the water frame by frame, as it is history-dependent:

- drops **grow** by the rain they catch: a cap of contact radius ``a`` (about a hemisphere,
  volume 2/3 pi a^3) collecting a water flux ``q`` over its area pi a^2 widens by ``da/dt =
  q / 2``. The flux on a forward-facing glass is ``R (1 + v / V_FALL)`` (the rain falling on it
  plus the rain the car drives into: `water_flux`);
- two drops that touch **merge** into one of their summed volume (``a = (a1^3 + a2^3)^(1/3)``)
  at their volume-weighted centre; a drop merges into the largest drop it touches;
- a grown or merged drop is a flatter lens: its magnification scales as ``1 / a`` (`lens_optics`:
  ``d / f_d``, ``f_d = a / (sin theta (n - 1))``), and it slides faster (in proportion to a).

Accretion is slow (25 mm/h at 80 km/h widens a drop by ~15 um/s, 0.1 px/s at KITTI's focal 10
cm from the glass): over a clip the water mostly grows by merging.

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

import torch
from torch import Tensor

from rainaug.lens.params import LensDropParams

__all__ = ["SLIDE_RADIUS", "V_FALL", "drops_at", "drops_over", "water_flux"]

SLIDE_RADIUS = 20.0  # px: the drop whose speed ``slide`` is
V_FALL = 6.5  # m/s: a typical raindrop's fall (a 2 mm drop, Atlas): the rain's own speed
MERGE_PASSES = 3  # merges per frame: a chain of touching drops joins within a frame or two


def water_flux(rain_rate: float, speed_kmh: float) -> float:
    """m/s of water reaching a forward-facing glass: ``R (1 + v / V_FALL)``.

    The rain rate is the flux through a horizontal surface; a car driving at v sweeps up the
    rain's water content, ``R / V_FALL`` per m^3, at v as well.

    Examples:
        >>> round(water_flux(25.0, 80.0) * 1e6, 1)  # um/s
        30.7
    """
    return rain_rate / 3.6e6 * (1 + speed_kmh / 3.6 / V_FALL)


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
    on_glass = _on_glass(drops, arrival, time, wiper_period)
    since = (time - arrival).clamp(min=0)
    size = drops.radius / SLIDE_RADIUS
    y = drops.y + slide * size * since
    x = drops.x + airflow * (speed_kmh / 100.0) * since
    return replace(drops, x=x, y=y, radius=drops.radius * on_glass)


def _on_glass(drops: LensDropParams, arrival: Tensor, time: float, wiper_period) -> Tensor:
    """``(B, K)``: which drops have landed by ``time`` and since the last wiper sweep."""
    if not (math.isfinite(time) and time >= 0):
        raise ValueError(f"time: expected seconds >= 0, got {time!r}")
    if wiper_period is not None and not (wiper_period > 0 and math.isfinite(wiper_period)):
        raise ValueError(f"wiper_period: expected seconds > 0 or None, got {wiper_period!r}")
    if arrival.shape != drops.x.shape:
        raise ValueError(f"arrival: expected {tuple(drops.x.shape)}, got {tuple(arrival.shape)}")
    last_wipe = 0.0 if wiper_period is None else math.floor(time / wiper_period) * wiper_period
    return (arrival <= time) & (arrival >= last_wipe)


def _merge(x: Tensor, y: Tensor, a: Tensor, on: Tensor) -> tuple[Tensor, ...]:
    """One merging pass over the drops ``on`` the glass; returns x, y, radius and who is kept.

    Each drop joins the largest drop it touches if that one touches no larger drop itself, so
    no volume is passed on twice; the summed volume sits at its volume-weighted centre.
    """
    gap = torch.hypot(x[..., :, None] - x[..., None, :], y[..., :, None] - y[..., None, :])
    touch = (gap < a[..., :, None] + a[..., None, :]) & on[..., :, None] & on[..., None, :]
    index = torch.arange(a.shape[-1], device=a.device)
    # j outranks i: larger, or as large and earlier (a strict order: no pair joins both ways)
    larger = (a[..., None, :] > a[..., :, None]) | (
        (a[..., None, :] == a[..., :, None]) & (index[None, :] < index[:, None])
    )
    above = touch & larger
    target = torch.where(above, a[..., None, :], -1.0).argmax(-1)  # the largest it touches
    leader = ~above.any(-1)
    joins = above.any(-1) & leader.gather(-1, target)
    into = torch.where(joins, target, index.expand_as(target))
    volume = a**3 * on
    total = torch.zeros_like(volume).scatter_add(-1, into, volume)
    cx = torch.zeros_like(volume).scatter_add(-1, into, volume * x)
    cy = torch.zeros_like(volume).scatter_add(-1, into, volume * y)
    kept = on & ~joins
    gained = kept & (total > volume)  # a drop that took none in keeps its values exactly
    safe = total.clamp(min=1e-12)
    x = torch.where(gained, cx / safe, x)
    y = torch.where(gained, cy / safe, y)
    return x, y, torch.where(gained, safe ** (1 / 3), a), kept


def drops_over(
    drops: LensDropParams,
    arrival: Tensor,
    times: list[float],
    *,
    slide: float = 20.0,
    airflow: float = 0.0,
    speed_kmh: float = 0.0,
    wiper_period: float | None = None,
    grow: float | Tensor = 0.0,
) -> list[LensDropParams]:
    """The water on the glass at each of ``times`` (increasing): slid, grown, merged, wiped.

    Args as `drops_at`, and ``grow``: px/s a drop's radius widens by the rain it catches, a
    number or one per sample ``(B,)`` (``water_flux / 2`` in metres, times ``f / d`` px per
    metre of glass; 0: no accretion).

    Examples:
        >>> from rainaug.lens.sampling import sample_lens_drops
        >>> drops = sample_lens_drops(1, 48, 160, count=(30, 30))
        >>> frames = drops_over(drops, torch.zeros(1, 30), [0.0, 1.0], grow=2.0)
        >>> bool((frames[1].radius > 0).sum() <= (frames[0].radius > 0).sum())  # merged
        True
    """
    grow = torch.as_tensor(grow, dtype=drops.radius.dtype).reshape(-1, 1)
    if not (bool(grow.isfinite().all()) and bool((grow >= 0).all())):
        raise ValueError(f"grow: expected px/s >= 0, got {grow.flatten().tolist()}")
    if not (math.isfinite(slide) and slide >= 0):
        raise ValueError(f"slide: expected px/s >= 0, got {slide!r}")
    if list(times) != sorted(times):
        raise ValueError(f"times: expected increasing seconds, got {list(times)!r}")
    x, y, a = drops.x, drops.y, drops.radius
    alive, now, out = torch.ones_like(a, dtype=torch.bool), 0.0, []
    for time in times:
        # landed, not wiped, not merged away, and a drop at all (radius 0: a slot left empty)
        on = alive & _on_glass(drops, arrival, time, wiper_period) & (drops.radius > 0)
        wet = (time - torch.maximum(arrival, torch.full_like(arrival, now))).clamp(min=0)
        size = a / SLIDE_RADIUS
        y = torch.where(on, y + slide * size * wet, y)
        x = torch.where(on, x + airflow * (speed_kmh / 100.0) * wet, x)
        a = torch.where(on, a + grow * wet, a)
        for _ in range(MERGE_PASSES):
            x, y, a, kept = _merge(x, y, a, on)
            alive, on = alive & (kept | ~on), kept
        # a flatter lens: magnification ~ 1 / contact radius (`lens_optics`)
        magnification = drops.magnification * drops.radius / a.clamp(min=1e-6)
        out.append(replace(drops, x=x, y=y, radius=a * on, magnification=magnification))
        now = time
    return out
