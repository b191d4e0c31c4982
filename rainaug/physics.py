"""Rain that falls in the scene: drops in 3D in front of a depth map, in mm/h and metres.

RCFLane paints a 2D layer over the picture; here every drop has a diameter, a distance and a fall
speed, and the rain rate R (mm/h) sets how many there are. The physics, each formula with its
source (every one is tested against the formula written out):

* drop sizes (Marshall & Palmer) and fall speeds (Atlas et al.): `rainaug.rainfall`;
* geometry, pinhole (`rainaug.camera.Camera`): a drop at distance Z is ``f D / Z`` pixels wide;
  over the exposure T it moves by ``(wind, v(D), -speed) T`` (x right, y down, z forward) and
  its streak is the projection of that path, so near streaks are long and wide, far ones short
  and thin, and a moving car sees them fan out from the image centre;
* defocus, thin lens: circle of confusion ``c = |Z - z_f| f^2 / (Z (z_f - f) N p)`` pixels
  (`circle_of_confusion`), a Gaussian of standard deviation ``sqrt(c^2 + w^2) / 4`` per depth
  slice (a disc of diameter d has standard deviation d / 4);
* occlusion: a drop at distance Z is drawn only where the scene is farther than Z;
* photometry, Garg & Nayar (2004, 2007): a pixel that a drop covers for tau of the exposure T is
  ``(1 - tau/T) I + (tau/T) E_drop``; a drop of image area ``a = pi w^2 / 4`` covers ``a T`` pixel
  seconds in all, so summed over the streak tau/T is ``a``, whatever the exposure: a long exposure
  spreads it thinner (faint streaks), a short one keeps it sharp. Overlapping drops combine as
  ``alpha = 1 - exp(-sum tau/T)``. ``E_drop`` is the environment light a drop refracts from its
  ~165 degree field of view, most of it from above the horizon (a drop shows the sky in its
  lower half): the mean colour of the image rows above the principal point, times ``drop_gain``;
* attenuation: rain extinction ``beta = 0.312 R^0.67`` per km (Weber et al., as in Tremblay et
  al.'s renderer) (`rain_extinction`), plus a fog visibility V's ``-ln(0.05) / V`` (extinctions
  add), Koschmieder ``t = exp(-beta Z)`` with airlight A: ``I t + A (1 - t)``.

How it is fast and differentiable: the drops between ``near`` and ``far`` metres are drawn per
depth slice (log-spaced) with static counts; each drop's path is sampled at points along the
exposure and splatted bilinearly (no per-drop loop); each slice's canvas is blurred by its width
and defocus; farther drops are too small to see one by one and act through the extinction. A
drop's presence is ``clamp(lambda - E_i, 0, 1)`` with ``E_i`` the arrival times of a unit Poisson
process, so the number of drops is Poisson(lambda) and still moves smoothly with the rain rate.
Gradients reach the image and every continuous parameter (rain rate, exposure, wind, speed,
drop gain, airlight, visibility), not the depth (occlusion is a step).

Context: Halder et al. (ICCV 2019) and Tremblay et al. (IJCV 2020) simulate particles and
render drop by drop, about 20 CPU seconds a frame as they report; not differentiable.

Examples:
    >>> img, depth = torch.rand(2, 3, 48, 160), torch.full((2, 1, 48, 160), 20.0)
    >>> params = sample_physical(2, rain_rate=25.0)
    >>> physical_rain(img, depth, params).shape
    torch.Size([2, 3, 48, 160])
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, fields
from types import MappingProxyType

import torch
from torch import Tensor

from rainaug._drops import draw_slices, plan_slices, streak_alpha
from rainaug._streaks import compute_dtype
from rainaug.camera import Camera
from rainaug.checks import check_image, check_unit_range, host_array, should_validate
from rainaug.rainfall import (
    MAX_DIAMETER,
    RAIN_CLASSES,
    circle_of_confusion,
    drop_concentration,
    fall_speed,
    marshall_palmer,
    rain_extinction,
    rain_rate_of,
    slope,
)
from rainaug.visibility import CONTRAST_THRESHOLD

__all__ = [
    "MAX_DIAMETER",
    "RAIN_CLASSES",
    "Camera",
    "PhysicalRainParams",
    "circle_of_confusion",
    "drop_concentration",
    "fall_speed",
    "marshall_palmer",
    "physical_rain",
    "rain_extinction",
    "rain_rate_of",
    "sample_drops",
    "sample_physical",
    "slope",
]

# WMO rain-rate classes in mm/h (violent: capped at 100 for sampling; any rate renders).
_FIELDS_HELP = {
    "rain_rate": "mm/h (> 0)",
    "exposure": "seconds (> 0)",
    "wind": "lateral wind in m/s, + to the right",
    "speed_kmh": "the camera's forward speed in km/h (>= 0)",
    "drop_gain": "drop radiance over the environment light (>= 0)",
    "airlight": "grey level of the airlight in [0, 1]",
    "visibility": "fog visibility in metres (> 0; inf: no fog)",
}


@dataclass(frozen=True)
class PhysicalRainParams:
    """One physical-rain draw: every field ``(B,)`` on the CPU; ``seed`` (int64) fixes the drops.

    Fields: ``rain_rate`` (mm/h), ``exposure`` (s), ``wind`` (m/s, + right), ``speed_kmh``
    (forward), ``drop_gain``, ``airlight``, ``visibility`` (m, inf: no fog), ``seed``.
    """

    rain_rate: Tensor
    exposure: Tensor
    wind: Tensor
    speed_kmh: Tensor
    drop_gain: Tensor
    airlight: Tensor
    visibility: Tensor
    seed: Tensor

    def __post_init__(self) -> None:
        batch = self.rain_rate.shape[0] if isinstance(self.rain_rate, Tensor) else None
        for field in fields(self):
            value = getattr(self, field.name)
            if not isinstance(value, Tensor) or value.ndim != 1 or value.shape[0] != batch:
                got = tuple(value.shape) if isinstance(value, Tensor) else type(value).__name__
                raise ValueError(f"{field.name}: expected a (B,) tensor like rain_rate, got {got}")

    @property
    def batch_size(self) -> int:
        """B."""
        return self.rain_rate.shape[0]

    def to_dict(self) -> dict[str, Tensor]:
        """The fields as a dict (kornia's params; `from_dict` reads it back)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, params: dict[str, Tensor]) -> PhysicalRainParams:
        """Build from `to_dict`'s dict; other keys (kornia's own) are ignored."""
        missing = [f.name for f in fields(cls) if f.name not in params]
        if missing:
            raise ValueError(
                f"params: missing {missing} (a draw has {list(_FIELDS_HELP)} and seed)"
            )
        return cls(**{f.name: params[f.name] for f in fields(cls)})


Range = float | tuple[float, float]

# What each field accepts: (lowest, highest, whether the lowest is allowed).
_VALID = {
    "rain_rate": (0.0, math.inf, False),
    "exposure": (0.0, 1.0, False),
    "wind": (-50.0, 50.0, True),
    "speed_kmh": (0.0, 300.0, True),
    "drop_gain": (0.0, 10.0, True),
    "airlight": (0.0, 1.0, True),
    "visibility": (0.0, math.inf, False),
}

# The defaults a draw takes for what is not given (exposure: the camera's).
DEFAULT_RANGES = MappingProxyType(
    {
        "wind": (-3.0, 3.0),
        "speed_kmh": 0.0,
        "drop_gain": (1.0, 1.3),
        "airlight": (0.6, 0.85),
        "visibility": math.inf,
    }
)


def check_range(name: str, value: object) -> tuple[float, float]:
    """A number or a ``(min, max)`` pair as a checked range of the field ``name``."""
    if isinstance(value, str) and name == "rain_rate":
        if value not in RAIN_CLASSES:
            raise ValueError(
                f"rain_rate: expected mm/h or a class of {list(RAIN_CLASSES)}, got {value!r}"
            )
        return RAIN_CLASSES[value]
    pair = (value, value) if isinstance(value, int | float) else value
    if isinstance(pair, bool) or not isinstance(pair, tuple | list) or len(pair) != 2:
        raise TypeError(f"{name}: expected a number or a (min, max) pair, got {value!r}")
    low, high = pair
    if any(isinstance(v, bool) or not isinstance(v, int | float) for v in pair):
        raise TypeError(f"{name}: expected numbers, got {value!r}")
    least, most, closed = _VALID[name]
    inside = (low >= least if closed else low > least) and high <= most and low <= high
    infinite_ok = name == "visibility" and low == high == math.inf
    if not (inside and (math.isfinite(high) or infinite_ok)):  # NaN fails every comparison
        bracket = "[" if closed else "("
        raise ValueError(
            f"{name}: expected {_FIELDS_HELP[name]}, min <= max in {bracket}{least}, {most}], "
            f"got {value!r}"
        )
    return float(low), float(high)


def sample_physical(
    batch: int,
    rain_rate: Range | str = "heavy",
    *,
    exposure: Range | None = None,
    camera: Camera | None = None,
    generator: torch.Generator | None = None,
    same_on_batch: bool = False,
    **ranges: Range,
) -> PhysicalRainParams:
    """Draw ``batch`` parameter sets uniformly from the ranges (a number fixes a field).

    Args:
        batch: number of samples.
        rain_rate: mm/h, a ``(min, max)`` range or a WMO class of `RAIN_CLASSES`.
        exposure: seconds; None: the camera's.
        camera: the camera whose exposure is the default (KITTI's by default).
        generator: a torch generator for reproducible draws (the global RNG otherwise).
        same_on_batch: one draw for the whole batch.
        **ranges: ``wind``, ``speed_kmh``, ``drop_gain``, ``airlight``, ``visibility``
            (defaults: `DEFAULT_RANGES`).

    Examples:
        >>> p = sample_physical(4, rain_rate="moderate", speed_kmh=100.0)
        >>> bool(((p.rain_rate >= 2.5) & (p.rain_rate <= 10)).all()), float(p.speed_kmh[0])
        (True, 100.0)
    """
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 0:
        raise ValueError(f"batch: expected an int >= 0, got {batch!r}")
    unknown = sorted(set(ranges) - set(DEFAULT_RANGES))
    if unknown:
        raise TypeError(f"{unknown[0]}: not a physical-rain parameter; expected {list(_VALID)}")
    camera = camera or Camera()
    chosen = {"rain_rate": rain_rate, "exposure": camera.exposure if exposure is None else exposure}
    chosen |= DEFAULT_RANGES | ranges
    draws = 1 if same_on_batch else batch
    drawn = {}
    for name, value in chosen.items():
        low, high = check_range(name, value)
        u = torch.rand(draws, generator=generator, dtype=torch.float64)
        drawn[name] = (low + (high - low) * u if high > low else torch.full_like(u, low)).float()
    drawn["seed"] = torch.randint(0, 2**31, (draws,), generator=generator)
    return PhysicalRainParams(**{k: v.expand(batch).clone() for k, v in drawn.items()})


SKY_DEPTH = 1e5  # metres: depth beyond it (the sky, inf) is treated as this far: airlight only


def _maxima(params: PhysicalRainParams, bounds: dict[str, float] | None) -> dict[str, float]:
    """The batch's largest rain rate, exposure, |wind| and speed: from ``bounds`` or the host."""
    if bounds is not None:
        return dict(bounds)
    host = _checked_on_host(params, ("rain_rate", "exposure", "wind", "speed_kmh"))
    return {
        "rain_rate": float(host["rain_rate"].max(initial=1.0)),
        "exposure": float(host["exposure"].max(initial=1e-3)),
        "wind": float(abs(host["wind"]).max(initial=0.0)),
        "speed_kmh": float(host["speed_kmh"].max(initial=0.0)),
    }


def _checked_on_host(params: PhysicalRainParams, names) -> dict:
    """``names``' values as host arrays, each refused by name when out of its range or NaN.

    A CPU tensor is viewed, not copied: free. On an accelerator it is one device-to-host copy.
    """
    host = {name: host_array(getattr(params, name)) for name in names}
    for name, values in host.items():
        least, most, closed = _VALID[name]
        ok = (values >= least) if closed else (values > least)
        if not (ok & (values <= most)).all():  # NaN fails too
            raise ValueError(f"params.{name}: expected {_FIELDS_HELP[name]}, got {values.tolist()}")
    return host


def sample_drops(
    params: PhysicalRainParams,
    camera: Camera,
    height: int,
    width: int,
    *,
    near: float = 0.5,
    far: float = 4.0,
    slices: int = 6,
    min_diameter: float = 1.0,
    bounds: dict[str, float] | None = None,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.float32,
) -> list[dict[str, Tensor]]:
    """The drops of each depth slice at mid-exposure: where they are, how big, whether present.

    Per slice a dict of ``(B, M)`` tensors: ``x``, ``y`` (pixels), ``z`` (metres, density ∝
    Z^2 as in a frustum), ``diameter`` (mm, Marshall-Palmer above ``min_diameter``, at most
    `MAX_DIAMETER`) and ``presence`` in [0, 1] (``clamp(lambda - E_i, 0, 1)``: Poisson(lambda)
    drops, lambda = concentration x volume), and the slice's ``volume`` (m^3, a float) and
    ``expected`` count ``(B,)``. M is a static bound (6 sigma above the batch's largest lambda).

    Examples:
        >>> p = sample_physical(1, rain_rate=25.0)
        >>> slices = sample_drops(p, Camera(), 375, 1242)
        >>> len(slices), slices[0]["x"].shape[0]
        (6, 1)
    """
    maxima, camera = _maxima(params, bounds), camera.scaled_to(height, width)
    plan = plan_slices(maxima, camera, height, width, near, far, slices, min_diameter)
    rate = params.rain_rate.to(device=device, dtype=dtype)[:, None]
    return draw_slices(params.seed, rate, plan, (height, width), min_diameter, dtype)


def check_depth(depth: object, img: Tensor, validate: bool | None) -> Tensor:
    """Check a ``(B, 1, H, W)`` depth map in metres beside ``img``; values where it is free."""
    if not isinstance(depth, Tensor):
        raise TypeError(
            f"depth: expected a (B, 1, H, W) tensor in metres, got {type(depth).__name__}"
        )
    expected = (img.shape[0], 1, *img.shape[-2:])
    if tuple(depth.shape) != expected:
        raise ValueError(f"depth: expected shape {expected} like img, got {tuple(depth.shape)}")
    if not depth.is_floating_point():
        raise TypeError(f"depth: expected floating-point metres, got dtype {depth.dtype}")
    if should_validate(validate, depth) and depth.numel():
        check_depth_values(depth.detach())
    return depth


def check_depth_values(depth: Tensor) -> None:
    """Refuse NaN, zero (sparse) or negative depth; warn on a median beyond 1 km (millimetres?)."""
    lowest = depth.min()  # NaN propagates
    if bool(lowest.isnan()):
        raise ValueError("depth: expected metres, got NaN")
    if float(lowest) == 0:
        raise ValueError(
            "depth: expected dense depth > 0 metres (sky as inf), got zeros: 0 marks missing "
            "measurements in sparse ground truth such as KITTI's; occlusion needs every pixel, "
            "so fill it first (depth completion, or the model's own prediction)"
        )
    if float(lowest) < 0:
        raise ValueError(f"depth: expected metres > 0, got values down to {float(lowest):.4g}")
    sample = depth[..., ::8, ::8].float()  # a median of ~1/64 of the pixels tells the unit
    sample = sample[sample.isfinite()]
    if sample.numel() and float(sample.median()) > 1000:
        warnings.warn(
            f"depth: median {float(sample.median()):.4g} m; is it in millimetres? (KITTI's PNGs "
            "hold depth x 256: divide by 256 for metres)",
            stacklevel=4,
        )


def physical_rain(
    img: Tensor,
    depth: Tensor,
    params: PhysicalRainParams,
    camera: Camera | None = None,
    *,
    near: float = 0.5,
    far: float = 4.0,
    slices: int = 6,
    min_diameter: float = 1.0,
    bounds: dict[str, float] | None = None,
    return_layers: bool = False,
    validate: bool | None = None,
) -> Tensor | dict[str, Tensor]:
    """Rain in the scene: attenuation by rain and fog, then the drops' streaks in front.

    Args:
        img: images in [0, 1].
        depth: the scene's depth in metres, dense (> 0; sky as ``inf``, treated as `SKY_DEPTH`).
        params: one draw per sample (`sample_physical`).
        camera: the camera; None: KITTI's (`rainaug.camera.Camera`), scaled to the image width.
        near: nearest drop distance in metres (nearer drops sit on the lens: not rain streaks).
        far: farthest streak distance in metres; farther rain acts through the extinction only.
        slices: depth slices between ``near`` and ``far`` (log-spaced).
        min_diameter: smallest drop drawn as a streak, mm (smaller ones only attenuate).
        bounds: the largest ``rain_rate``, ``exposure``, ``wind`` (absolute) and ``speed_kmh``
            any sample may have; they size the drop and point counts, so giving them keeps the
            shapes static (``torch.compile``) and reads no parameter on the host.
        return_layers: also return ``streaks`` (alpha, the share of each pixel drops cover),
            ``transmission`` (t) and ``attenuated`` (before the streaks).
        validate: check the pixel and depth values (None: on CPU input only, no device sync).

    Returns:
        The rainy images (clamped to [0, 1]), or a dict with ``output`` and the layers.

    Shape:
        - img: ``(B, C, H, W)``, C = 1 or 3; depth: ``(B, 1, H, W)``.
        - Output: ``(B, C, H, W)``; layers ``(B, 1, H, W)`` (``attenuated``: as img).

    Examples:
        >>> img = torch.rand(1, 3, 64, 200)
        >>> depth = torch.linspace(2, 60, 64).view(1, 1, 64, 1).expand(1, 1, 64, 200)
        >>> p = sample_physical(1, rain_rate=50.0, exposure=0.002)
        >>> layers = physical_rain(img, depth, p, return_layers=True)
        >>> sorted(layers)
        ['attenuated', 'output', 'streaks', 'transmission']
        >>> bool(layers["streaks"].max() > 0)
        True
    """
    check_image(img)
    check_depth(depth, img, validate)
    if not isinstance(params, PhysicalRainParams):
        raise TypeError(f"params: expected PhysicalRainParams, got {type(params).__name__}")
    if params.batch_size != img.shape[0]:
        raise ValueError(f"params: expected batch size {img.shape[0]}, got {params.batch_size}")
    on_host = all(getattr(params, name).device.type == "cpu" for name in _VALID)
    if on_host and not torch.compiler.is_compiling():  # free to read (a graph cannot branch)
        _checked_on_host(params, tuple(_VALID))
    if not 0 < near < far < math.inf:
        raise ValueError(f"near/far: expected 0 < near < far metres, got {near!r}, {far!r}")
    if isinstance(slices, bool) or not isinstance(slices, int) or slices < 1:
        raise ValueError(f"slices: expected an int >= 1, got {slices!r}")
    if not 0 < min_diameter < MAX_DIAMETER:
        raise ValueError(f"min_diameter: expected mm in (0, {MAX_DIAMETER}), got {min_diameter!r}")
    if should_validate(validate, img):
        check_unit_range(img)
    dtype = compute_dtype(img.dtype)
    x, z = img.to(dtype), depth.to(dtype).clamp(max=SKY_DEPTH)
    height, width = img.shape[-2:]
    camera = (camera or Camera()).scaled_to(height, width)
    if not isinstance(camera, Camera):
        raise TypeError(f"camera: expected a rainaug.Camera, got {type(camera).__name__}")
    column = {
        f: getattr(params, f).to(device=img.device, dtype=dtype).view(-1, 1, 1, 1)
        for f in _FIELDS_HELP
    }
    beta = (
        rain_extinction(column["rain_rate"]) - math.log(CONTRAST_THRESHOLD) / column["visibility"]
    )
    transmission = torch.exp2(z * (-math.log2(math.e) * beta))  # exp(-beta z); exp2 is faster
    airlight = column["airlight"]
    drops = sample_drops(
        params, camera, height, width, near=near, far=far, slices=slices,
        min_diameter=min_diameter, bounds=bounds, device=z.device, dtype=z.dtype,
    )  # fmt: skip
    streaks = streak_alpha(drops, column, camera, z, min_diameter)
    horizon = max(1, min(height, math.ceil(camera.center()[1])))  # the rows above the horizon
    seen_above = _attenuated(x[..., :horizon, :], transmission[..., :horizon, :], airlight)
    environment = column["drop_gain"] * seen_above.mean(dim=(2, 3), keepdim=True)
    # (1 - alpha) (I t + A (1 - t)) + alpha E = I t (1 - alpha) + (A (1 - t) (1 - alpha) + alpha E):
    # the per-pixel maps are one channel, so only two passes touch the three-channel image
    uncovered = 1 - streaks
    light = torch.addcmul(airlight * (1 - transmission) * uncovered, streaks, environment)
    output = torch.addcmul(light, x, transmission * uncovered).clamp_(0, 1).to(img.dtype)
    if not return_layers:
        return output
    attenuated = _attenuated(x, transmission, airlight)
    layers = {"streaks": streaks, "transmission": transmission, "attenuated": attenuated}
    return {k: v.to(img.dtype) for k, v in layers.items()} | {"output": output}


def _attenuated(x: Tensor, transmission: Tensor, airlight: Tensor) -> Tensor:
    """Koschmieder: ``I t + A (1 - t)``."""
    return torch.addcmul(airlight, x - airlight, transmission)
