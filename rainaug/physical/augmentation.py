"""``PhysicalRainAug``: rain in the scene (`rainaug.physics`) as a kornia augmentation."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
from kornia.augmentation.random_generator import RandomGeneratorBase
from torch import Tensor

from rainaug.core.augmentation import RainAugmentation
from rainaug.core.checks import host_array
from rainaug.physical.camera import Camera
from rainaug.physical.params import DEFAULT_RANGES, PhysicalRainParams, field_range
from rainaug.physical.render import physical_rain, render
from rainaug.physical.sampling import sample_physical

__all__ = ["PhysicalRainAug"]

RangeArg = float | tuple[float, float] | None


class PhysicalRainGenerator(RandomGeneratorBase):
    """Draws `rainaug.physics.PhysicalRainParams` for kornia (global torch RNG, on the CPU)."""

    def __init__(self, ranges: dict[str, tuple[float, float]]) -> None:
        super().__init__()
        self.ranges = ranges

    def __repr__(self) -> str:
        return ", ".join(f"{k}={v}" for k, v in self.ranges.items())

    def make_samplers(self, device: torch.device, dtype: torch.dtype) -> None:
        """Nothing to build: `rainaug.physics.sample_physical` draws on the CPU."""

    def forward(
        self, batch_shape: tuple[int, ...], same_on_batch: bool = False
    ) -> dict[str, Tensor]:
        """Draw one parameter set per sample of ``batch_shape`` = (B, C, H, W)."""
        ranges = dict(self.ranges)
        params = sample_physical(
            batch_shape[0],
            ranges.pop("rain_rate"),
            exposure=ranges.pop("exposure"),
            same_on_batch=same_on_batch,
            **ranges,
        )
        return params.to_dict()


class PhysicalRainAug(RainAugmentation):
    """Physically based rain in the scene, from a depth map in metres, as a kornia augmentation.

    Each argument is a number or a ``(min, max)`` range drawn uniformly per sample; the call
    needs the batch's dense depth: ``aug(images, depth=depth)`` (kornia's
    ``AugmentationSequential`` passes no depth: call it on its own, before or after one). It
    replays `last_params` exactly (the drops come from the stored ``seed``) and reads no value
    on the accelerator (the drop counts are sized from the ranges' upper ends). As in kornia,
    an empty batch comes back empty, ``p=0`` returns the input, and the output is clamped to
    [0, 1].

    Args:
        rain_rate: mm/h, or a WMO class of `rainaug.physics.RAIN_CLASSES` (``"heavy"``).
        exposure: seconds; None: the camera's.
        wind: lateral wind in m/s, + to the right.
        speed_kmh: the camera's forward speed in km/h.
        drop_gain: drop radiance over the light a drop sees (estimated from the image).
        airlight: airlight over the image's horizon sky (1: as estimated).
        visibility: fog visibility in metres added to the rain's extinction (inf: none).
        wetness: how wet the road is, 0 (dry: the default) to 1; the road is found from the
            depth and ``camera.height`` (`rainaug.physics.wet_road`).
        puddles: the share of a wet road under standing water (a mirror).
        camera: the camera (`rainaug.Camera`; KITTI's by default), scaled to the width.
        near: nearest streak distance in metres.
        far: farthest streak distance in metres.
        p: probability of raining each sample.
        same_on_batch: one draw for the whole batch.
        keepdim: keep a ``(C, H, W)`` input's shape.
        validate: check the pixel and depth values (None: on CPU input, no device sync).

    Shape:
        - Input: ``(B, C, H, W)``, ``(C, H, W)`` or ``(H, W)`` in [0, 1]; depth of the same
          rank with one channel (``(B, 1, H, W)``, ``(1, H, W)``, ``(H, W)``), metres.
        - Output: as the input.

    Examples:
        >>> aug = PhysicalRainAug(rain_rate="heavy", speed_kmh=(0, 50))
        >>> img, depth = torch.rand(2, 3, 64, 200), torch.full((2, 1, 64, 200), 15.0)
        >>> aug(img, depth=depth).shape
        torch.Size([2, 3, 64, 200])
        >>> rainy = aug(img, depth=depth)
        >>> torch.equal(rainy, aug(img, params=aug.last_params.to_dict(), depth=depth))
        True
    """

    def __init__(
        self,
        rain_rate: RangeArg | str = "heavy",
        exposure: RangeArg = None,
        wind: RangeArg = None,
        speed_kmh: RangeArg = None,
        drop_gain: RangeArg = None,
        airlight: RangeArg = None,
        visibility: RangeArg = None,
        wetness: RangeArg = None,
        puddles: RangeArg = None,
        camera: Camera | None = None,
        near: float = 0.1,
        far: float = 4.0,
        p: float = 1.0,
        same_on_batch: bool = False,
        keepdim: bool = False,
        validate: bool | None = None,
    ) -> None:
        if camera is not None and not isinstance(camera, Camera):
            raise TypeError(f"camera: expected a rainaug.Camera, got {type(camera).__name__}")
        if not 0 < near < far < math.inf:
            raise ValueError(f"near/far: expected 0 < near < far metres, got {near!r}, {far!r}")
        super().__init__(p, same_on_batch, keepdim, validate, depth=None)
        self.camera, self.near, self.far = camera or Camera(), float(near), float(far)
        given = {"wind": wind, "speed_kmh": speed_kmh, "drop_gain": drop_gain}
        given |= {"airlight": airlight, "visibility": visibility}
        given |= {"wetness": wetness, "puddles": puddles}
        self.ranges = {
            "rain_rate": field_range("rain_rate", rain_rate),
            "exposure": field_range(
                "exposure", self.camera.exposure if exposure is None else exposure
            ),
        } | {
            name: field_range(name, DEFAULT_RANGES[name] if value is None else value)
            for name, value in given.items()
        }
        self._param_generator = PhysicalRainGenerator(self.ranges)
        self._replayed = True  # until a call says its params were drawn here: check them

    @property
    def bounds(self) -> dict[str, float]:
        """The largest rain rate, exposure, |wind|, speed, wetness a draw can have (static)."""
        wind = self.ranges["wind"]
        return {
            "rain_rate": self.ranges["rain_rate"][1],
            "exposure": self.ranges["exposure"][1],
            "wind": max(abs(wind[0]), abs(wind[1])),
            "speed_kmh": self.ranges["speed_kmh"][1],
            "wetness": self.ranges["wetness"][1],
        }

    def stereo(self, left: Tensor, right: Tensor, *, depth: Tensor, depth_right: Tensor,
               baseline: float = 0.54, params: dict | None = None):  # fmt: skip
        """A stereo pair rained by the same drops: each at its own disparity ``f B / Z``.

        ``baseline``: the right camera's offset in metres (KITTI: 0.54); ``params=
        aug.last_views`` replays the pair. Shapes: ``(B, C, H, W)`` views, ``(B, 1, H, W)``
        depths (each view's own).

        Examples:
            >>> aug = PhysicalRainAug(rain_rate=25.0)
            >>> img, depth = torch.rand(1, 3, 48, 160), torch.full((1, 1, 48, 160), 20.0)
            >>> left, right = aug.stereo(img, img, depth=depth, depth_right=depth)
            >>> left.shape == right.shape, torch.equal(left, right)
            (True, False)
        """
        from rainaug.physical.views import rain_stereo

        return rain_stereo(self, left, right, depth, depth_right, baseline, params)

    def sequence(self, clip: Tensor, *, depth: Tensor, interval: float = 0.1,
                 poses: Tensor | None = None, params: dict | None = None) -> Tensor:  # fmt: skip
        """A ``(B, T, C, H, W)`` clip rained by drops that fall from frame to frame.

        ``interval``: seconds between frames (KITTI: 0.1). Without ``poses`` the camera drives
        straight on at the draw's ``speed_kmh``; ``poses``, ``(B, T, 4, 4)`` camera-to-world
        (any world: each clip is re-based on its first frame; KITTI's from
        `rainaug.core.poses`), move and turn it through world-fixed drops, and the draw's speed
        only draws the streaks within an exposure. ``params=aug.last_views`` replays the clip.

        Examples:
            >>> aug = PhysicalRainAug(rain_rate=25.0)
            >>> clip, depth = torch.rand(1, 3, 3, 48, 160), torch.full((1, 3, 1, 48, 160), 20.0)
            >>> aug.sequence(clip, depth=depth).shape
            torch.Size([1, 3, 3, 48, 160])
        """
        from rainaug.physical.views import rain_sequence

        return rain_sequence(self, clip, depth, interval, params, poses)

    params_type = PhysicalRainParams

    def apply_transform(
        self,
        input: Tensor,
        params: dict[str, Tensor],
        flags: dict[str, Any],
        transform: Tensor | None = None,
    ) -> Tensor:
        """Rain the batch with the drawn ``params`` in front of ``flags["depth"]``."""
        depth = flags["depth"]
        if depth is None:
            raise ValueError(
                "depth: PhysicalRainAug needs the scene's depth in metres: aug(img, depth=depth)"
            )
        drawn = PhysicalRainParams.from_dict(params)
        if self._replayed:  # the caller's params: checked, and the bounds raised to cover them
            return physical_rain(
                input, depth, drawn, self.camera, near=self.near, far=self.far,
                bounds=_covering(self.bounds, drawn), validate=flags.get("validate"),
            )  # fmt: skip
        # drawn here from the ranges checked in __init__: nothing to check or read again
        return render(
            input, depth, drawn, self.camera, near=self.near, far=self.far,
            bounds=self.bounds, validate=flags.get("validate"),
        )  # fmt: skip

    def forward(self, input: Any, params: dict[str, Tensor] | None = None, **kwargs: Any) -> Any:
        """Rain a float tensor; ``depth=`` (required) gives the scene's depth in metres."""
        if isinstance(input, np.ndarray):
            raise TypeError(
                "input: expected a tensor; for numpy images use "
                "rainaug.integrations.albumentations.PhysicalRain"
            )
        self._replayed = params is not None
        return super().forward(input, params, **kwargs)


def _covering(bounds: dict[str, float], drawn: PhysicalRainParams) -> dict[str, float]:
    """``bounds``, raised where params drawn elsewhere (CPU, free to read) go beyond them.

    The ranges' upper ends keep the shapes static; replayed params from a wider augmentation
    must not lose drops to a count sized for narrower ranges.
    """
    covering = dict(bounds)
    for name in bounds:
        values = getattr(drawn, name)
        if values.device.type == "cpu" and values.numel():  # a host view: no op dispatched
            covering[name] = max(covering[name], float(np.abs(host_array(values)).max()))
    return covering
