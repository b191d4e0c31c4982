"""RCFLane parameters: the per-sample draw (`RCFLaneParams`) and the samplers.

The ranges, presets and mixtures live in `rainaug.presets` (re-exported here).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import torch
from torch import Tensor

from rainaug.presets import (
    _RANGE_SPECS,
    MIXTURES,
    PRESETS,
    REFERENCE_WIDTH,
    RainComponent,
    Range,
    _odd_count,
    check_ranges,
    preset_names,
)

__all__ = [
    "MIXTURES",
    "PRESETS",
    "REFERENCE_WIDTH",
    "RCFLaneParams",
    "RainComponent",
    "StreakBounds",
    "check_ranges",
    "preset_names",
    "sample_mixture",
    "sample_params",
    "sample_preset",
]


# Fields drawn once per streak layer; with several layers they are (B, layers) tensors.
STREAK_FIELDS = ("density", "length", "angle", "width", "noise_seed")


@dataclass(frozen=True)
class RCFLaneParams:
    """One RCFLane draw for a batch: every field has the batch as its first dimension.

    ``noise_seed`` fixes the drop positions, so a draw replays exactly from its params alone.
    With several streak layers the streak fields (``density, length, angle, width,
    noise_seed``) are ``(B, layers)``. ``opacity`` ``(B,)`` scales every streak layer of a sample
    (capped at 1); left out, it is 1, the paper's rain layer.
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
    opacity: Tensor | None = None  # None: 1 (the paper's R), also for draws saved before it

    def __post_init__(self) -> None:
        if self.opacity is None:
            object.__setattr__(self, "opacity", torch.ones_like(self.beta))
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
        """Build from a dict holding every field (extra keys, such as kornia's, are ignored).

        ``opacity`` may be missing (draws saved before it existed): it is then 1.
        """
        missing = [f.name for f in fields(cls) if f.name not in params and f.name != "opacity"]
        if missing:
            raise ValueError(f"params: missing RCFLane fields {missing}")
        given = [f.name for f in fields(cls) if f.name in params]
        return cls(**{name: torch.as_tensor(params[name]) for name in given})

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
        """Inverse of `records`."""
        integer = {"length", "width", "noise_seed"}
        defaults = {"opacity": 1.0}  # manifests written before the field existed
        return cls(
            **{
                f.name: torch.tensor(
                    [r.get(f.name, defaults.get(f.name)) for r in records],
                    dtype=torch.long if f.name in integer else torch.float64,
                )
                for f in fields(cls)
            }
        )


@dataclass(frozen=True)
class StreakBounds:
    """Static upper bounds on a draw's streak sizes, for code whose shapes must not depend on it.

    ``rcflane(..., bounds=b)`` sizes the drop list and the kernel canvas from these Python
    numbers instead of the parameters' values: no shape depends on a draw, device parameters
    are never read back, and under ``torch.compile(fullgraph=True)`` one graph serves every draw.
    Values beyond the bounds raise where they can be read for free (CPU parameters, not traced).

    Args:
        length: the longest streak, which is the kernel canvas size (>= 1).
        width: the widest Gaussian blur.
        density: the largest drop density.

    Examples:
        >>> StreakBounds.for_preset("rainkitti", width=621)  # streaks scaled to half of 1242 px
        StreakBounds(length=20, width=1, density=0.016)
    """

    length: int
    width: int
    density: float

    def __post_init__(self) -> None:
        for name, low in (("length", 1), ("width", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"StreakBounds.{name}: expected an int >= {low}, got {value!r}")
        if not 0 <= self.density <= 1:
            raise ValueError(f"StreakBounds.density: expected [0, 1], got {self.density!r}")

    def drops(self, height: int, width: int) -> int:
        """The most drops a ``height`` x ``width`` image can get (one spare for float rounding)."""
        return min(math.ceil(self.density * height * width) + 1, height * width)

    @classmethod
    def from_ranges(
        cls,
        ranges: Mapping[str, object] | None,
        width: int | None = None,
        reference_width: float | None = None,
    ) -> StreakBounds:
        """The bounds of `sample_params`' draws from ``ranges`` for images ``width`` wide."""
        r = check_ranges(ranges)
        low, high = (int(v) for v in r["width"])
        widest = high if high % 2 else max(low, high - 1)  # draws are odd
        top = {
            "length": torch.tensor([int(r["length"][1])]),
            "width": torch.tensor([widest]),
            "density": torch.tensor([float(r["density"][1])], dtype=torch.float64),
        }
        if reference_width is not None:
            if width is None:
                raise ValueError("width: required with reference_width (the image width)")
            top = _scale_streaks(top, width / reference_width)  # monotone: maxima stay maxima
        return cls(int(top["length"]), int(top["width"]), float(top["density"]))

    @classmethod
    def for_preset(
        cls, name: str, width: int, reference_width: float | None = REFERENCE_WIDTH
    ) -> StreakBounds:
        """The bounds of `sample_preset`'s draws (a preset or every mixture component)."""
        if name in MIXTURES:
            each = [cls.from_ranges(c.ranges, width, reference_width) for c in MIXTURES[name]]
            return cls(*(max(getattr(b, f) for b in each) for f in ("length", "width", "density")))
        if name not in PRESETS:
            raise ValueError(f"name: expected a preset in {preset_names()}, got {name!r}")
        return cls.from_ranges(PRESETS[name], width, reference_width)


def _check_image_size(height: object, width: object) -> None:
    """Parameters are drawn for an image of at least 1x1 pixels: nothing else can be rained."""
    for name, value in (("height", height), ("width", width)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name}: expected an image size >= 1 pixel, got {value!r}")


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
        ranges: name -> number or (min, max); see `check_ranges`.
        generator: a CPU ``torch.Generator`` (default: the global RNG, kornia's convention).
        same_on_batch: one draw shared by every sample.
        layers: streak layers per sample (1: the paper's single layer, fields of shape ``(B,)``;
            more: streak fields of shape ``(B, layers)``).
        reference_width: the image width the ranges are meant for (`REFERENCE_WIDTH` for
            the presets); lengths and blur widths are scaled by ``width / reference_width``
            and the density by its inverse. None keeps the ranges in pixels of this image.
        device: where the returned tensors live.
        dtype: float dtype of the continuous parameters.

    Returns:
        The draw, every field of batch size B.

    Examples:
        >>> p = sample_params(4, 374, 1238, generator=torch.Generator().manual_seed(0))
        >>> p.batch_size, p.length.dtype
        (4, torch.int64)
        >>> sample_params(2, 96, 320, layers=3, reference_width=1242).length.shape
        torch.Size([2, 3])
    """
    _check_image_size(height, width)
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
    # Drawn last, and only from a real range: every draw made before opacity existed replays.
    low, high = r["opacity"]
    draw["opacity"] = (
        _uniform((n,), low, high, generator) if high > low else torch.full((n,), float(low))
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
    """Streaks drawn at the reference width, seen at ``scale`` times that width.

    Lengths and blur widths stay in their documented ranges (1-99 px): an image far wider than
    the reference gets the longest, widest streaks there are, not a blur of unbounded size.
    """
    max_length, max_width = int(_RANGE_SPECS["length"][1]), int(_RANGE_SPECS["width"][1])
    length = torch.floor(draw["length"] * scale + 0.5).long().clamp(1, max_length)  # half up
    half = torch.floor((draw["width"] * scale - 1) / 2 + 0.5).long()
    width = 2 * half.clamp(0, (max_width - 1) // 2) + 1  # odd, at most max_width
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
        reference_width: see `sample_params`.
        device: where the returned tensors live.
        dtype: float dtype of the continuous parameters.

    Returns:
        The draw, with streak fields of shape ``(B, layers)`` when any component has several.

    Examples:
        >>> p = sample_mixture(5, 96, 320, MIXTURES["mixed"], reference_width=REFERENCE_WIDTH)
        >>> p.batch_size, p.layers
        (5, 3)
    """
    _check_image_size(height, width)
    if not components or not all(isinstance(c, RainComponent) for c in components):
        raise TypeError(
            f"components: expected a non-empty tuple of RainComponent, got {components!r}"
        )
    weights = [float(c.weight) for c in components]  # checked as numbers: no tensor read
    if min(weights) < 0 or sum(weights) <= 0 or not all(map(math.isfinite, weights)):
        raise ValueError(f"components: expected weights >= 0 with a positive sum, got {weights}")
    layers = max(c.layers for c in components)
    if batch_size == 0:  # an empty batch: an empty draw of the mixture's shape
        options = {"reference_width": reference_width, "device": device, "dtype": dtype}
        return sample_params(0, height, width, components[0].ranges, layers=layers, **options)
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
    """Draw from a preset of `PRESETS` or a mixture of `MIXTURES`, scaled to the image.

    What ``RCFLaneAug.from_preset(name)`` draws, with an explicit generator: the way to build a
    fixed (held-out) rainy set.

    Examples:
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
