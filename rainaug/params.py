"""RCFLane parameters: the per-sample draw, its ranges, the presets and the sampler."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any

import torch
from torch import Tensor

__all__ = [
    "MIXTURES",
    "PRESETS",
    "REFERENCE_WIDTH",
    "RCFLaneParams",
    "RainComponent",
    "check_ranges",
    "preset_names",
    "sample_mixture",
    "sample_params",
    "sample_preset",
]

Range = tuple[float, float]

# Presets are defined at KITTI's width (1242 px, the paper's RainKITTI frames). With
# ``reference_width`` set, streak lengths and blur widths scale with the image width and the drop
# density by its inverse, so a 320-px image gets the streaks a downscaled rainy frame would have
# and the rain covers the same share of it. Fog needs no scaling: its formula already adapts to
# the image size through S = sqrt(max(H, W)).
REFERENCE_WIDTH = 1242
# Fields drawn once per streak layer; with several layers they are (B, layers) tensors.
STREAK_FIELDS = ("density", "length", "angle", "width", "noise_seed")

# name: (lowest allowed, highest allowed, kind). Kinds: "float", "int", "odd" (odd int).
_RANGE_SPECS: dict[str, tuple[float, float, str]] = {
    "density": (
        0.0,
        1.0,
        "float",
    ),  # fraction of pixels that are drops (recipe value v = 25600 * density)
    "length": (1, 99, "int"),  # streak length in pixels; the recipe's scale 1 - L/100 must stay > 0
    "angle": (-90.0, 90.0, "float"),  # degrees from vertical, counter-clockwise positive
    "width": (1, 99, "odd"),  # Gaussian blur size of the streak kernel
    "beta": (0.0, 1.0, "float"),  # streak brightness
    "gamma": (0.0, 1.0, "float"),  # daylight kept: 1 = day, lower = toward night
    "dark": (0.0, 1.0, "float"),  # darkening level D
    "fog_lambda": (0.0, math.inf, "float"),  # fog thickness
    "fog_A": (0.0, 1.0, "float"),  # atmospheric light
    "fog_center_jitter": (0.0, 0.5, "float"),  # fog centre moves by up to this fraction of H and W
}

PRESETS: Mapping[str, Mapping[str, Range]] = MappingProxyType(
    {
        "none": {
            "density": (0.0, 0.0),
            "length": (1, 1),
            "angle": (0.0, 0.0),
            "width": (1, 1),
            "beta": (0.0, 0.0),
            "gamma": (1.0, 1.0),
            "dark": (0.0, 0.0),
            "fog_lambda": (0.0, 0.0),
            "fog_A": (0.0, 0.0),
            "fog_center_jitter": (0.0, 0.0),
        },
        "light": {
            "density": (0.001, 0.003),
            "length": (10, 20),
            "angle": (-20.0, 20.0),
            "width": (1, 3),
            "beta": (0.5, 0.7),
            "gamma": (0.85, 1.0),
            "dark": (0.0, 0.1),
            "fog_lambda": (0.0, 0.03),
            "fog_A": (0.6, 0.8),
            "fog_center_jitter": (0.0, 0.05),
        },
        # The paper's RainKITTI setting: moderate rain, darkening and central fog.
        "rainkitti": {
            "density": (0.002, 0.008),
            "length": (20, 40),
            "angle": (-30.0, 30.0),
            "width": (3, 3),
            "beta": (0.6, 0.9),
            "gamma": (0.6, 0.9),
            "dark": (0.0, 0.1),
            "fog_lambda": (0.02, 0.06),
            "fog_A": (0.6, 0.9),
            "fog_center_jitter": (0.0, 0.05),
        },
        "heavy": {
            "density": (0.006, 0.012),
            "length": (30, 50),
            "angle": (-40.0, 40.0),
            "width": (3, 5),
            "beta": (0.8, 1.0),
            "gamma": (0.5, 0.8),
            "dark": (0.0, 0.1),
            "fog_lambda": (0.06, 0.1),
            "fog_A": (0.7, 0.9),
            "fog_center_jitter": (0.0, 0.1),
        },
    }
)


@dataclass(frozen=True)
class RainComponent:
    """One component of a rain mixture: parameter ranges, streak layers and a weight.

    ``layers`` streak layers are drawn independently from the same ranges (lengths, angles and
    widths differ) and screen-blended, ``R = 1 - prod(1 - R_i)``: heavy rain seen at several
    distances.
    """

    ranges: Mapping[str, Range]
    layers: int = 1
    weight: float = 1.0


def _preset_with(name: str, **changes: Range) -> dict[str, Range]:
    return dict(PRESETS[name]) | changes


# Rain wider than one preset, for restorers that must meet other generators' rain: the paper's
# setting, heavy multi-layer streaks, streaks without fog, and fog with little rain.
MIXTURES: Mapping[str, tuple[RainComponent, ...]] = MappingProxyType(
    {
        "mixed": (
            RainComponent(PRESETS["rainkitti"], layers=1, weight=0.3),
            RainComponent(
                _preset_with("heavy", width=(1, 5), beta=(0.6, 1.0)), layers=3, weight=0.25
            ),
            RainComponent(
                _preset_with(
                    "light",
                    density=(0.002, 0.01),
                    length=(10, 50),
                    angle=(-35.0, 35.0),
                    width=(1, 5),
                    beta=(0.5, 1.0),
                    fog_lambda=(0.0, 0.01),
                ),
                layers=2,
                weight=0.25,
            ),
            RainComponent(
                _preset_with(
                    "rainkitti", density=(0.0, 0.002), gamma=(0.5, 0.95), fog_lambda=(0.03, 0.08)
                ),
                layers=1,
                weight=0.2,
            ),
        )
    }
)


def _as_range(name: str, value: object) -> Range:
    """A number or a ``(min, max)`` pair, checked against the parameter's bounds and kind."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        value = (value, value)
    if not (isinstance(value, tuple | list) and len(value) == 2):
        raise TypeError(f"{name}: expected a number or a (min, max) pair, got {value!r}")
    low, high = value
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
        raise TypeError(f"{name}: expected numbers, got {value!r}")
    if not (math.isfinite(low) and math.isfinite(high)):
        raise ValueError(f"{name}: expected finite bounds, got {value!r}")
    if low > high:
        raise ValueError(f"{name}: expected min <= max, got ({low}, {high})")
    bound_low, bound_high, kind = _RANGE_SPECS[name]
    if low < bound_low or high > bound_high:
        raise ValueError(
            f"{name}: expected values in [{bound_low}, {bound_high}], got ({low}, {high})"
        )
    if kind in ("int", "odd") and (low != int(low) or high != int(high)):
        raise ValueError(f"{name}: expected integer bounds, got ({low}, {high})")
    if kind == "odd" and _odd_count(int(low), int(high)) == 0:
        raise ValueError(f"{name}: expected a range holding an odd size, got ({low}, {high})")
    return (low, high)


def _odd_count(low: int, high: int) -> int:
    first = low if low % 2 else low + 1
    return max(0, (high - first) // 2 + 1)


def check_ranges(
    ranges: Mapping[str, object] | None = None, base: str = "rainkitti"
) -> dict[str, Range]:
    """Validate parameter ranges; missing names take the ``base`` preset's range.

    Args:
        ranges: name -> number or (min, max). Names: ``density, length, angle, width, beta,
            gamma, dark, fog_lambda, fog_A, fog_center_jitter``.
        base: the preset that fills missing names.

    Returns:
        A complete dict of ``(min, max)`` ranges.

    Example:
        >>> check_ranges({"beta": 0.5})["beta"]
        (0.5, 0.5)
    """
    if base not in PRESETS:
        raise ValueError(f"base: expected one of {sorted(PRESETS)}, got {base!r}")
    ranges = dict(ranges or {})
    unknown = sorted(set(ranges) - set(_RANGE_SPECS))
    if unknown:
        raise TypeError(
            f"ranges: unknown parameter names {unknown}; expected names in {list(_RANGE_SPECS)}"
        )
    merged = dict(PRESETS[base]) | ranges
    return {name: _as_range(name, merged[name]) for name in _RANGE_SPECS}


@dataclass(frozen=True)
class RCFLaneParams:
    """One RCFLane draw for a batch: every field has the batch as its first dimension.

    ``noise_seed`` fixes the drop positions, so a draw replays exactly from its params alone.
    With several streak layers the streak fields (``density, length, angle, width,
    noise_seed``) are ``(B, layers)``.
    """

    density: Tensor
    length: Tensor  # long
    angle: Tensor
    width: Tensor  # long, odd
    beta: Tensor
    gamma: Tensor
    dark: Tensor
    fog_lambda: Tensor
    fog_A: Tensor
    fog_center: Tensor  # (B, 2): (row, col) in pixels
    noise_seed: Tensor  # long

    def __post_init__(self) -> None:
        batch = self.density.shape[0] if self.density.ndim else -1
        layers = tuple(self.density.shape[1:2])  # () for one streak layer, (N,) for several
        for f in fields(self):
            value = getattr(self, f.name)
            trailing = (2,) if f.name == "fog_center" else layers if f.name in STREAK_FIELDS else ()
            if not isinstance(value, Tensor) or tuple(value.shape) != (batch, *trailing):
                got = tuple(value.shape) if isinstance(value, Tensor) else type(value).__name__
                raise ValueError(
                    f"RCFLaneParams.{f.name}: expected shape {(batch, *trailing)}, got {got}"
                )

    @property
    def batch_size(self) -> int:
        """Number of samples B."""
        return self.density.shape[0]

    @property
    def layers(self) -> int:
        """Streak layers per sample (the streak fields are ``(B, layers)`` when above 1)."""
        return self.density.shape[1] if self.density.ndim == 2 else 1

    def to(
        self, device: torch.device | str | None = None, dtype: torch.dtype | None = None
    ) -> RCFLaneParams:
        """Move to a device; float fields take ``dtype``, integer fields stay long."""
        moved = {}
        for f in fields(self):
            value = getattr(self, f.name)
            cast = dtype if value.is_floating_point() else None
            moved[f.name] = value.to(device=device, dtype=cast, non_blocking=True)
        return RCFLaneParams(**moved)

    def to_dict(self) -> dict[str, Tensor]:
        """The fields as a dict of tensors (kornia's params layout)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, params: Mapping[str, Any]) -> RCFLaneParams:
        """Build from a dict holding every field (extra keys, such as kornia's, are ignored)."""
        missing = [f.name for f in fields(cls) if f.name not in params]
        if missing:
            raise ValueError(f"params: missing RCFLane fields {missing}")
        return cls(**{f.name: torch.as_tensor(params[f.name]) for f in fields(cls)})

    @classmethod
    def cat(cls, draws: list[RCFLaneParams]) -> RCFLaneParams:
        """Concatenate draws along the batch."""
        return cls(**{f.name: torch.cat([getattr(d, f.name) for d in draws]) for f in fields(cls)})

    def records(self) -> list[dict[str, Any]]:
        """One plain dict of Python numbers per sample (for JSON manifests)."""
        columns = {k: v.detach().cpu().tolist() for k, v in self.to_dict().items()}
        return [{k: column[i] for k, column in columns.items()} for i in range(self.batch_size)]

    @classmethod
    def from_records(cls, records: list[Mapping[str, Any]]) -> RCFLaneParams:
        """Inverse of :meth:`records`."""
        integer = {"length", "width", "noise_seed"}
        return cls(
            **{
                f.name: torch.tensor(
                    [r[f.name] for r in records],
                    dtype=torch.long if f.name in integer else torch.float64,
                )
                for f in fields(cls)
            }
        )


def sample_params(
    batch_size: int,
    height: int,
    width: int,
    ranges: Mapping[str, object] | None = None,
    *,
    generator: torch.Generator | None = None,
    same_on_batch: bool = False,
    layers: int = 1,
    reference_width: float | None = None,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.float32,
) -> RCFLaneParams:
    """Draw RCFLane parameters uniformly from ``ranges`` (default: the ``rainkitti`` preset).

    The draw is made on the CPU (the global torch RNG, or ``generator``) and then moved, so one
    seed gives the same parameters, and the same drop positions, on every device.

    Args:
        batch_size: number of samples B.
        height: image height (places the fog centre).
        width: image width.
        ranges: name -> number or (min, max); see :func:`check_ranges`.
        generator: a CPU ``torch.Generator`` (default: the global RNG, kornia's convention).
        same_on_batch: one draw shared by every sample.
        layers: streak layers per sample (1: the paper's single layer, fields of shape ``(B,)``;
            more: streak fields of shape ``(B, layers)``).
        reference_width: the image width the ranges are meant for (:data:`REFERENCE_WIDTH` for
            the presets); lengths and blur widths are scaled by ``width / reference_width``
            and the density by its inverse. None keeps the ranges in pixels of this image.
        device: where the returned tensors live.
        dtype: float dtype of the continuous parameters.

    Returns:
        The draw, every field of batch size B.

    Example:
        >>> p = sample_params(4, 374, 1238, generator=torch.Generator().manual_seed(0))
        >>> p.batch_size, p.length.dtype
        (4, torch.int64)
        >>> sample_params(2, 96, 320, layers=3, reference_width=1242).length.shape
        torch.Size([2, 3])
    """
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 0:
        raise ValueError(f"batch_size: expected an int >= 0, got {batch_size!r}")
    if isinstance(layers, bool) or not isinstance(layers, int) or layers < 1:
        raise ValueError(f"layers: expected an int >= 1, got {layers!r}")
    if reference_width is not None and not reference_width > 0:
        raise ValueError(f"reference_width: expected a width > 0 or None, got {reference_width!r}")
    r = check_ranges(ranges)
    n = 1 if same_on_batch else batch_size
    streak_shape = (n,) if layers == 1 else (n, layers)
    draw = {
        name: _uniform((n,), *r[name], generator)
        for name in ("beta", "gamma", "dark", "fog_lambda", "fog_A")
    }
    draw |= _draw_streaks(r, streak_shape, generator)
    if reference_width is not None:
        draw |= _scale_streaks(draw, width / reference_width)
    jitter = _uniform((n,), *r["fog_center_jitter"], generator)[:, None]
    offset = jitter * (2 * torch.rand(n, 2, generator=generator, dtype=torch.float64) - 1)
    draw["fog_center"] = torch.tensor([height // 2, width // 2]) + offset * torch.tensor(
        [height, width]
    )
    draw = {k: v.expand(batch_size, *v.shape[1:]) for k, v in draw.items()}
    return RCFLaneParams(**draw).to(device, dtype)


def _uniform(
    shape: tuple[int, ...], low: float, high: float, generator: torch.Generator | None
) -> Tensor:
    return low + (high - low) * torch.rand(shape, generator=generator, dtype=torch.float64)


def _draw_streaks(
    r: Mapping[str, Range], shape: tuple[int, ...], generator: torch.Generator | None
) -> dict[str, Tensor]:
    draw = {name: _uniform(shape, *r[name], generator) for name in ("density", "angle")}
    low, high = (int(v) for v in r["length"])
    draw["length"] = (
        (low + (high - low + 1) * torch.rand(shape, generator=generator)).long().clamp(max=high)
    )
    low, high = (int(v) for v in r["width"])
    first, count = (low if low % 2 else low + 1), _odd_count(low, high)
    odd_index = (count * torch.rand(shape, generator=generator)).long().clamp(max=count - 1)
    draw["width"] = first + 2 * odd_index
    draw["noise_seed"] = torch.randint(0, 2**31 - 1, shape, generator=generator)
    return draw


def _scale_streaks(draw: Mapping[str, Tensor], scale: float) -> dict[str, Tensor]:
    """Streaks drawn at the reference width, seen at ``scale`` times that width."""
    max_length = int(_RANGE_SPECS["length"][1])
    length = torch.floor(draw["length"] * scale + 0.5).long().clamp(1, max_length)  # half up
    width = 2 * torch.floor((draw["width"] * scale - 1) / 2 + 0.5).long().clamp_min(0) + 1  # odd
    density = (draw["density"] / scale).clamp(max=1.0)
    return {"length": length, "width": width, "density": density}


def sample_mixture(
    batch_size: int,
    height: int,
    width: int,
    components: tuple[RainComponent, ...],
    *,
    generator: torch.Generator | None = None,
    reference_width: float | None = None,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.float32,
) -> RCFLaneParams:
    """Draw each sample from one component of a rain mixture, chosen by the weights.

    Every component is drawn for the whole batch (parameters are tiny) and each sample keeps its
    own component's row. Components with fewer streak layers than the mixture's most get
    empty extra layers (density 0), so every sample has the same ``layers``.

    Args:
        batch_size: number of samples B.
        height: image height.
        width: image width.
        components: e.g. ``MIXTURES["mixed"]``.
        generator: a CPU ``torch.Generator`` (default: the global RNG).
        reference_width: see :func:`sample_params`.
        device: where the returned tensors live.
        dtype: float dtype of the continuous parameters.

    Returns:
        The draw, with streak fields of shape ``(B, layers)`` when any component has several.

    Example:
        >>> p = sample_mixture(5, 96, 320, MIXTURES["mixed"], reference_width=REFERENCE_WIDTH)
        >>> p.batch_size, p.layers
        (5, 3)
    """
    if not components or not all(isinstance(c, RainComponent) for c in components):
        raise TypeError(
            f"components: expected a non-empty tuple of RainComponent, got {components!r}"
        )
    weights = [float(c.weight) for c in components]  # checked as numbers: no tensor read
    if min(weights) < 0 or sum(weights) <= 0 or not all(map(math.isfinite, weights)):
        raise ValueError(f"components: expected weights >= 0 with a positive sum, got {weights}")
    layers = max(c.layers for c in components)
    choice = torch.multinomial(
        torch.tensor(weights, dtype=torch.float64),
        batch_size,
        replacement=True,
        generator=generator,
    )
    draws = [
        _padded_layers(
            sample_params(
                batch_size,
                height,
                width,
                c.ranges,
                generator=generator,
                layers=c.layers,
                reference_width=reference_width,
                dtype=torch.float64,
            ),
            layers,
        ).to_dict()
        for c in components
    ]
    picked = {
        name: torch.stack([d[name] for d in draws])[choice, torch.arange(batch_size)]
        for name in draws[0]
    }
    return RCFLaneParams(**picked).to(device, dtype)


def _padded_layers(params: RCFLaneParams, layers: int) -> RCFLaneParams:
    """``params`` with ``layers`` streak layers: missing ones are empty (density 0)."""
    if layers == 1:
        return params
    fields_ = params.to_dict()
    for name in STREAK_FIELDS:
        value = fields_[name].reshape(params.batch_size, -1)
        missing = layers - value.shape[1]
        fill = torch.zeros_like(value[:, :1]) if name == "density" else value[:, :1]
        fields_[name] = torch.cat([value, fill.expand(-1, missing)], dim=1)
    return RCFLaneParams(**fields_)


def preset_names() -> list[str]:
    """Every name :func:`sample_preset` and ``RCFLaneAug.from_preset`` accept."""
    return sorted(PRESETS) + sorted(MIXTURES)


def sample_preset(
    name: str,
    batch_size: int,
    height: int,
    width: int,
    *,
    generator: torch.Generator | None = None,
    reference_width: float | None = REFERENCE_WIDTH,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.float32,
) -> RCFLaneParams:
    """Draw from a preset of :data:`PRESETS` or a mixture of :data:`MIXTURES`, scaled to the image.

    What ``RCFLaneAug.from_preset(name)`` draws, with an explicit generator: the way to build a
    fixed (held-out) rainy set.

    Example:
        >>> g = torch.Generator().manual_seed(0)
        >>> sample_preset("rainkitti", 2, 96, 320, generator=g).length.tolist()  # 20-40 at 1242
        [6, 7]
    """
    options = {"generator": generator, "reference_width": reference_width, "device": device}
    if name in MIXTURES:
        return sample_mixture(batch_size, height, width, MIXTURES[name], dtype=dtype, **options)
    if name not in PRESETS:
        raise ValueError(f"name: expected a preset in {preset_names()}, got {name!r}")
    return sample_params(batch_size, height, width, PRESETS[name], dtype=dtype, **options)
