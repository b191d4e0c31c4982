"""The Photoshop rain recipe of the deraining benchmarks (Rain100L/H, Rain200L/H, Rain1400).

Those datasets were rendered with the rain recipe of the Photoshop tutorials their papers cite,
one streak layer per rain direction:

1. a black layer gets Gaussian noise (Filter > Add Noise, monochromatic):
   ``N = clip(a z, 0, 1)``, ``z ~ N(0, 1)`` per pixel, ``a`` the ``amount``;
2. a slight Gaussian blur of ``blur`` pixels (sigma);
3. Levels keep only the brightest specks: ``clip((x - black) / (white - black), 0, 1)``;
4. a motion blur of ``length`` pixels at ``angle`` (degrees from vertical, counter-clockwise
   positive, as everywhere in rainaug) turns the specks into streaks;
5. a second Levels brightens them: ``R = min(1, gain * x)``;
6. each layer is screened onto the image at its ``opacity`` ``o_i``; together
   ``R = 1 - prod_i (1 - o_i R_i)`` and ``out = img + R (1 - img)``.

Heavy benchmark rain is dense, long, bright streaks in several directions, far heavier than
RCFLane's ``rainkitti``. No darkening, no fog: the benchmarks have none. Every value is per
sample and per layer; the noise is a counter-based hash of ``(seed, pixel)`` (Box-Muller), the
same on CPU and GPU for a seed.

Examples:
    >>> img = torch.rand(2, 3, 48, 64)
    >>> params = sample_photoshop("photoshop_heavy", 2, 48, 64)
    >>> photoshop_rain(img, params).shape
    torch.Size([2, 3, 48, 64])
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from types import MappingProxyType

import torch
from kornia.filters import gaussian_blur2d
from kornia.geometry.transform import rotate
from torch import Tensor

from rainaug._filter2d import filter2d_reflect101
from rainaug._streaks import GOLDEN32, MASK32, compute_dtype, hash32, mul32
from rainaug.checks import check_image

__all__ = [
    "PHOTOSHOP_PRESETS",
    "PHOTOSHOP_REFERENCE_WIDTH",
    "PhotoshopParams",
    "photoshop_rain",
    "photoshop_streaks",
    "sample_photoshop",
]

# Rain100/Rain200 frames are BSD images, 481 px wide: lengths are given at that width and scale
# with the image's.
PHOTOSHOP_REFERENCE_WIDTH = 481

PHOTOSHOP_PRESETS = MappingProxyType(
    {
        # Rain100L/Rain200L: one direction, thin sparse streaks (about 27 dB rainy, as those sets).
        "photoshop_light": {
            "layers": 1,
            "amount": (0.7, 0.9),
            "blur": (0.5, 0.6),
            "black": (0.68, 0.74),
            "white": (0.85, 0.95),
            "length": (15.0, 35.0),
            "angle": (-25.0, 25.0),
            "gain": (3.0, 5.0),
            "opacity": (0.7, 0.9),
        },
        # Rain100H/Rain200H: dense, long, bright streaks in three directions (about 13-14 dB).
        "photoshop_heavy": {
            "layers": 3,
            "amount": (0.8, 1.0),
            "blur": (0.5, 0.7),
            "black": (0.55, 0.65),
            "white": (0.8, 0.9),
            "length": (25.0, 50.0),
            "angle": (-35.0, 35.0),
            "gain": (3.0, 5.0),
            "opacity": (0.8, 1.0),
        },
    }
)


@dataclass(frozen=True)
class PhotoshopParams:
    """One draw of the recipe: every field ``(B, N)`` (N streak layers), on the CPU.

    ``seed`` is int64; the rest float. Fields are those of the module docstring's steps.
    """

    amount: Tensor
    blur: Tensor
    black: Tensor
    white: Tensor
    length: Tensor
    angle: Tensor
    gain: Tensor
    opacity: Tensor
    seed: Tensor

    def __post_init__(self) -> None:
        shape = self.amount.shape
        for field in fields(self):
            value = getattr(self, field.name)
            if not isinstance(value, Tensor) or value.shape != shape or value.ndim != 2:
                got = tuple(value.shape) if isinstance(value, Tensor) else type(value).__name__
                raise ValueError(f"{field.name}: expected a (B, N) tensor like amount, got {got}")
        if bool((self.white <= self.black).any()):
            raise ValueError("white: expected white points above the black points")
        if bool((self.length < 1).any()) or bool((self.blur < 0).any()):
            raise ValueError("length/blur: expected length >= 1 and blur >= 0")

    @property
    def batch_size(self) -> int:
        """B."""
        return self.amount.shape[0]


def sample_photoshop(
    preset: str, batch: int, height: int, width: int, *, generator: torch.Generator | None = None
) -> PhotoshopParams:
    """Draw ``batch`` samples uniformly from a preset's ranges, sized for ``width``.

    Lengths scale by ``width / PHOTOSHOP_REFERENCE_WIDTH``. The blur does not: it sets how many
    noise specks pass the Levels threshold, a per-pixel statistic (scaled, a narrow image would
    get far denser rain).

    Examples:
        >>> p = sample_photoshop("photoshop_heavy", 4, 64, 96)
        >>> p.length.shape
        torch.Size([4, 3])
    """
    if preset not in PHOTOSHOP_PRESETS:
        raise ValueError(f"preset: expected one of {sorted(PHOTOSHOP_PRESETS)}, got {preset!r}")
    if height < 1 or width < 1:
        raise ValueError(f"height/width: expected positive sizes, got {height}x{width}")
    ranges = dict(PHOTOSHOP_PRESETS[preset])
    shape = (batch, ranges.pop("layers"))
    scale = width / PHOTOSHOP_REFERENCE_WIDTH
    draw = {}
    for name, (low, high) in ranges.items():
        draw[name] = low + (high - low) * torch.rand(
            shape, generator=generator, dtype=torch.float64
        )
    draw["length"] = (draw["length"] * scale).clamp(min=1)
    seed = torch.randint(0, 2**31, shape, generator=generator)
    return PhotoshopParams(**{k: v.float() for k, v in draw.items()}, seed=seed)


def _gaussian_noise(seed: Tensor, height: int, width: int, dtype, device) -> Tensor:
    """Standard normal noise ``(K, 1, H, W)`` hashed from ``(seed, pixel)`` (Box-Muller)."""
    pixel = torch.arange(height * width, device=device)
    key = hash32(seed.to(device)[:, None] & MASK32)
    first = hash32((key + mul32(2 * pixel, GOLDEN32)) & MASK32)
    second = hash32((key + mul32(2 * pixel + 1, GOLDEN32)) & MASK32)
    u1 = (first.to(dtype) + 1) / 2**32  # (0, 1]: log is finite
    u2 = second.to(dtype) / 2**32
    z = torch.sqrt(-2 * torch.log(u1)) * torch.cos(2 * math.pi * u2)
    return z.view(-1, 1, height, width)


def _motion_kernels(length: Tensor, angle: Tensor, dtype, device) -> Tensor:
    """Normalised line kernels ``(K, S, S)``: ``length`` px through the centre, at ``angle``.

    A vertical line of the sample's length (fractional end taps) on a common odd canvas, rotated
    by kornia's bilinear ``rotate``; as Photoshop's Motion Blur, it averages along the line.
    """
    longest = math.ceil(float(length.max()))
    canvas = longest + 2 if longest % 2 else longest + 3  # odd, one pixel spare for the rotation
    offset = (torch.arange(canvas, device=device, dtype=dtype) - canvas // 2).abs()
    half = (length.to(device=device, dtype=dtype) / 2)[:, None]
    taps = (half + 0.5 - offset[None]).clamp(0, 1)  # (K, S): 1 inside, fractional at the ends
    kernel = torch.zeros(len(length), 1, canvas, canvas, device=device, dtype=dtype)
    kernel[:, 0, :, canvas // 2] = taps
    kernel = rotate(kernel, angle.to(device=device, dtype=dtype))[:, 0]
    return kernel / kernel.sum(dim=(1, 2), keepdim=True).clamp_min(1e-12)


def photoshop_streaks(
    params: PhotoshopParams,
    height: int,
    width: int,
    *,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.float32,
) -> Tensor:
    """The streak layer R of the recipe: the layers at their opacities, screen-blended, in [0, 1].

    Shape:
        - Output: ``(B, 1, H, W)``.

    Examples:
        >>> p = sample_photoshop("photoshop_light", 2, 32, 48)
        >>> photoshop_streaks(p, 32, 48).shape
        torch.Size([2, 1, 32, 48])
    """
    batch, layers = params.amount.shape
    flat = {f.name: getattr(params, f.name).reshape(-1) for f in fields(params)}
    column = {k: v.to(device=device, dtype=dtype)[:, None, None, None] for k, v in flat.items()}
    noise = column["amount"] * _gaussian_noise(flat["seed"], height, width, dtype, device)
    noise = noise.clamp(0, 1)  # a layer holds [0, 1]: Add Noise clips at black and white
    sigma = flat["blur"].to(device=device, dtype=dtype)[:, None].expand(-1, 2).clamp_min(1e-3)
    radius = max(1, math.ceil(3 * float(flat["blur"].max())))
    noise = gaussian_blur2d(noise, 2 * radius + 1, sigma, border_type="reflect")
    specks = ((noise - column["black"]) / (column["white"] - column["black"])).clamp(0, 1)
    kernels = _motion_kernels(flat["length"], flat["angle"], dtype, device)
    streaks = (column["gain"] * filter2d_reflect101(specks, kernels)).clamp(0, 1)
    streaks = (column["opacity"] * streaks).view(batch, layers, height, width)
    return 1 - (1 - streaks).prod(dim=1, keepdim=True)


def photoshop_rain(
    img: Tensor, params: PhotoshopParams, *, return_layers: bool = False
) -> Tensor | dict[str, Tensor]:
    """Screen the recipe's streak layers onto ``img``: ``out = img + R (1 - img)``.

    With ``return_layers``: ``rain`` (R, the share of each pixel the streaks cover) and
    ``output``.

    Shape:
        - img: ``(B, C, H, W)`` in [0, 1]; Output: the same; ``rain``: ``(B, 1, H, W)``.

    Examples:
        >>> img = torch.zeros(1, 3, 32, 32)
        >>> p = sample_photoshop("photoshop_heavy", 1, 32, 32)
        >>> bool((photoshop_rain(img, p) >= img).all())  # screen only brightens
        True
    """
    check_image(img)
    if params.batch_size != img.shape[0]:
        raise ValueError(f"params: expected batch size {img.shape[0]}, got {params.batch_size}")
    dtype = compute_dtype(img.dtype)
    x = img.to(dtype)
    rain = photoshop_streaks(params, *img.shape[-2:], device=img.device, dtype=dtype)
    output = torch.addcmul(x, rain, 1 - x).to(img.dtype)
    return {"rain": rain.to(img.dtype), "output": output} if return_layers else output
