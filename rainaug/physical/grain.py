"""The far rain as the grain it is: drops beyond ``far`` as a per-pixel texture, not as drops.

Between ``far`` (a few metres) and `GRAIN_DEPTH` a frame holds millions of drops, each a
sub-pixel streak. Their sum at a pixel is a random coverage whose mean and variance follow from
Marshall-Palmer, the camera and Garg & Nayar. A drop of diameter D at distance Z covers ``a =
(pi / 4) (f D / Z)^2`` pixel-exposures in all (tau/T summed over its streak), spread over the
``L + 1`` pixels its streak of ``L = c / Z`` px crosses, ``c = T (f |v(D), wind| + r s)`` (fall,
wind, and the camera's speed s seen ``r`` = a quarter diagonal from the centre). With ``n(D) dD``
drops per m^3 and ``Z^2 / f^2`` m^2 of a pixel's cone per metre:

* mean per pixel: ``m = (pi / 4) int N(D) D^2 dD`` per metre of depth;
* variance: ``V = int int N(D) (pi / 4)^2 f^2 D^4 / (Z (c + Z)) dZ dD``, whose integral over Z is
  ``ln(Z / (c + Z)) / c``.

The mean is the veil Weber's extinction already draws (`rain_extinction`), so the grain adds
the fluctuation only, zero-mean at each depth: between ``far`` and ``3 far`` the few drops a
pixel sees are sparse bright impulses (Poisson counts with ``lambda = m^2 / V`` events of ``V /
m`` each, drawn smoothly as the drops are), farther the many tiny ones add up to Gaussian
noise. The impulses are spread over short streaks of the band's typical length. Both stop at
the scene's depth: a wall at 6 m has only the grain in front of it.

The noise comes from a fixed texture (the same on every device), shifted per sample by its
seed: replay is exact, and nothing is drawn from a generator.

Examples:
    >>> m, v = grain_moments(torch.tensor([25.0]), torch.tensor([0.002]), torch.zeros(1),
    ...                      torch.zeros(1), Camera(), far=4.0)
    >>> m.shape, bool((v[:, 1:] >= v[:, :-1]).all())  # cumulative over the depth nodes
    (torch.Size([1, 33]), True)
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from rainaug.physical.camera import Camera
from rainaug.physical.rainfall import MAX_DIAMETER, fall_speed, marshall_palmer
from rainaug.physical.volume import TYPICAL_SPEED

__all__ = ["GRAIN_DEPTH", "grain_moments", "normal_noise", "rain_grain"]

GRAIN_DEPTH = 100.0  # metres: beyond it a drop covers under 1 % of a pixel; the veil alone
_NODES = 32  # log-spaced depth intervals of the moments' table
_DIAMETERS = 48  # quadrature nodes over the drop sizes
_IMPULSE_BAND = 3.0  # impulses from far to this many times far, Gaussian noise beyond
_MAX_GRAIN_STREAK = 16  # px: the grain streaks' length capacity
_TILE = (509, 1021)  # the noise texture, prime-sized so that its repeats do not line up
_TILES: dict[tuple, Tensor] = {}


def _depth_nodes(far: float) -> list[float]:
    return [far * (GRAIN_DEPTH / far) ** (k / _NODES) for k in range(_NODES + 1)]


def grain_moments(rain_rate, exposure, wind, speed, camera: Camera, *, far: float,
                  min_diameter: float = 1.0) -> tuple[Tensor, Tensor]:  # fmt: skip
    """Cumulative mean and variance of the grain's coverage from ``far`` to each depth node.

    ``rain_rate`` (mm/h), ``exposure`` (s), ``wind`` (m/s), ``speed`` (m/s): ``(B,)``. Returns two
    ``(B, K + 1)`` tables at ``far (GRAIN_DEPTH / far)^(k / K)`` metres, k = 0..K (zero at k = 0).
    """
    dtype = rain_rate.dtype if rain_rate.dtype == torch.float64 else torch.float32
    diameter = torch.linspace(min_diameter, MAX_DIAMETER, _DIAMETERS, dtype=dtype,
                              device=rain_rate.device)  # fmt: skip
    step = (MAX_DIAMETER - min_diameter) / (_DIAMETERS - 1)
    weight = torch.full_like(diameter, step)
    weight[[0, -1]] = step / 2  # the trapezoid rule
    n = marshall_palmer(diameter, rain_rate.to(dtype)[:, None]) * weight  # (B, D) per m^3
    d = diameter * 1e-3
    quarter_diagonal = math.hypot(*camera.image_size) / 4
    lateral = torch.hypot(fall_speed(diameter), wind.to(dtype)[:, None])
    c = exposure.to(dtype)[:, None] * (camera.focal * lateral + quarter_diagonal * speed[:, None])
    z = torch.tensor(_depth_nodes(far), dtype=dtype, device=rain_rate.device)
    mean = (math.pi / 4) * (n * d**2).sum(-1, keepdim=True) * (z - far)  # (B, K + 1)
    per_drop = n * (math.pi / 4) ** 2 * camera.focal**2 * d**4 / c  # (B, D)
    log_ratio = torch.log(z / (c[..., None] + z))  # (B, D, K + 1)
    variance = (per_drop[..., None] * (log_ratio - log_ratio[..., :1])).sum(1)
    return mean, variance


def _at_depth(tables: tuple[Tensor, ...], depth: Tensor, far: float) -> list[Tensor]:
    """Each cumulative ``(B, K + 1)`` table at each pixel's depth ``(B, 1, H, W)``, lerped."""
    u = torch.log(depth.clamp(far, GRAIN_DEPTH) / far) * (_NODES / math.log(GRAIN_DEPTH / far))
    flat = u.detach().floor().clamp(0, _NODES - 1).long().flatten(1)
    weight = u.flatten(1) - flat
    return [
        torch.lerp(table.gather(1, flat), table.gather(1, flat + 1), weight).view_as(depth)
        for table in tables
    ]


def _noise(seed: Tensor, height: int, width: int, device, dtype, shift=None) -> Tensor:
    """``(B, 3, H, W)``: two Poisson arrival times and a standard normal per pixel.

    A fixed texture (drawn once on the CPU: the same on every device) shifted by each seed.
    """
    key = (device, dtype)
    if key not in _TILES:
        u = torch.rand((3, *_TILE), generator=torch.Generator().manual_seed(20261224)).double()
        u = u.clamp(1e-9, 1 - 1e-9)
        first, second = -torch.log(u[0]), -torch.log(u[0]) - torch.log(u[1])
        normal = torch.erfinv(2 * u[2] - 1) * math.sqrt(2)
        _TILES[key] = torch.stack((first, second, normal)).to(device=device, dtype=dtype)
    tile = _TILES[key].flatten(1)
    seed = seed.to(device)
    dy, dx = (seed % _TILE[0]).view(-1, 1, 1), ((seed // _TILE[0]) % _TILE[1]).view(-1, 1, 1)
    if shift is not None:  # a view's move, px (B, 2): the texture slides with its drops
        moved = shift.to(device).round().long()
        dx, dy = dx - moved[:, 0].view(-1, 1, 1), dy - moved[:, 1].view(-1, 1, 1)
    rows = (torch.arange(height, device=device).view(1, -1, 1) + dy) % _TILE[0]
    cols = (torch.arange(width, device=device).view(1, 1, -1) + dx) % _TILE[1]
    index = (rows * _TILE[1] + cols).flatten(1)  # (B, H W)
    return tile[:, index].permute(1, 0, 2).reshape(-1, 3, height, width)


def normal_noise(seed: Tensor, channels: int, height: int, width: int, *, device=None,
                 dtype=torch.float32) -> Tensor:  # fmt: skip
    """``(B, C, H, W)`` standard normal noise from the fixed texture, shifted per seed and channel.

    Examples:
        >>> a = normal_noise(torch.tensor([3, 4]), 3, 8, 8)
        >>> a.shape, torch.equal(a[0], normal_noise(torch.tensor([3]), 3, 8, 8)[0])
        (torch.Size([2, 3, 8, 8]), True)
    """
    seed = seed.to(device=device, dtype=torch.long).view(-1, 1)
    shifted = (seed * 3 + torch.arange(channels, device=device) * 104729 + 1).view(-1)
    noise = _noise(shifted, height, width, device or seed.device, dtype)[:, 2]
    return noise.view(-1, channels, height, width)


def _streaked(impulses: Tensor, length: Tensor) -> Tensor:
    """Each impulse drawn down a streak of ``length`` px ``(B,)`` (a running sum per column)."""
    batch, _, height, width = impulses.shape
    total = torch.cumsum(impulses, dim=2)
    total = torch.cat((torch.zeros_like(total[:, :, :1]), total), dim=2)  # (B, 1, H + 1, W)
    rows = torch.arange(1, height + 1, device=impulses.device).view(1, 1, -1, 1)
    start = (rows - length.view(-1, 1, 1, 1)).clamp(min=0).expand(batch, 1, height, width)
    return total[:, :, 1:] - total.gather(2, start)


def rain_grain(depth: Tensor, p: dict[str, Tensor], camera: Camera, *, far: float,
               min_diameter: float = 1.0, shift: Tensor | None = None) -> Tensor:  # fmt: skip
    """The far rain's coverage fluctuation ``(B, 1, H, W)`` (zero-mean at each depth).

    ``p``: ``(B, 1, 1, 1)`` ``rain_rate``, ``exposure``, ``wind``, ``speed_kmh`` and the int
    ``seed`` ``(B,)``; ``depth`` in metres; ``shift``: ``(B, 2)`` px the texture slides in a
    view (`rainaug.physical.volume.grain_shift`).
    """
    column = {k: p[k].view(-1) for k in ("rain_rate", "exposure", "wind", "speed_kmh")}
    speed = column["speed_kmh"] / 3.6
    mean, variance = grain_moments(column["rain_rate"], column["exposure"], column["wind"],
                                   speed, camera, far=far, min_diameter=min_diameter)  # fmt: skip
    mean, variance = mean.to(depth.dtype), variance.to(depth.dtype)
    band = min(_NODES, math.ceil(_NODES * math.log(_IMPULSE_BAND) / math.log(GRAIN_DEPTH / far)))
    edge = far * (GRAIN_DEPTH / far) ** (band / _NODES)
    near_m, near_v = _at_depth((mean, variance), depth.clamp(max=edge), far)
    (all_v,) = _at_depth((variance,), depth, far)
    far_v = all_v - near_v
    u = _noise(p["seed"], *depth.shape[-2:], depth.device, depth.dtype, shift)
    # impulses: lambda = m^2 / V events of V / m each, spread over streaks of `length` px (a
    # 2 mm drop's at 2 far); a pixel starts one at rate lambda / length, up to two (Poisson
    # arrivals). The count is a step; gradients reach the rain through the events' size.
    typical = TYPICAL_SPEED * camera.focal / (2 * far)
    length = (column["exposure"] * typical).round().clamp(1, _MAX_GRAIN_STREAK).long()
    rate = near_m.square() / near_v.clamp_min(1e-20) / length.view(-1, 1, 1, 1)
    count = (u[:, :1] < rate).to(depth.dtype) + (u[:, 1:2] < rate)
    impulses = _streaked(count * (near_v / near_m.clamp_min(1e-20)), length)
    # beyond: many tiny drops, a Gaussian
    return impulses - near_m + u[:, 2:3] * far_v.clamp_min(0).sqrt()
