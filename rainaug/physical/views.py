"""A stereo pair and a clip rained by one field of drops (`rainaug.physical.volume`).

`PhysicalRainAug.stereo` and `PhysicalRainAug.sequence` call these: one draw per sample, every
view rendered from it, so the right view's streaks are the left view's drops at their own
disparity and consecutive frames show the same drops falling.
"""

from __future__ import annotations

import torch
from torch import Tensor

from rainaug.physical.params import PhysicalRainParams
from rainaug.physical.render import physical_rain, render


def _draw(aug, images: Tensor, params: dict | None):
    """The batch's draw and which samples rain (or the given ``params``'), and whether fresh."""
    if params is not None:
        return PhysicalRainParams.from_dict(params["rain"]), params["raining"], False
    drawn = aug._param_generator(tuple(images.shape), aug.same_on_batch)
    raining = torch.rand(images.shape[0]) < aug.p  # probability p per sample
    return PhysicalRainParams.from_dict(drawn), raining, True


def _rain(aug, img, depth, drawn, fresh, view, rig_width: float) -> Tensor:
    bounds = aug.bounds | {"rig_width": rig_width}
    kwargs = {"near": aug.near, "far": aug.far, "bounds": bounds, "view": view}
    if fresh:  # drawn from the augmentation's checked ranges: nothing to check again
        return render(img, depth, drawn, aug.camera, **kwargs)
    return physical_rain(img, depth, drawn, aug.camera, **kwargs)


def rain_stereo(aug, left, right, depth, depth_right, baseline, params):
    """The pair rained by the same drops; the right camera ``baseline`` m to the right."""
    if not (isinstance(baseline, int | float) and 0 < baseline < 10):
        raise ValueError(f"baseline: expected metres in (0, 10), got {baseline!r}")
    if left.shape != right.shape:
        raise ValueError(f"right: expected the left view's shape {tuple(left.shape)}, got "
                         f"{tuple(right.shape)}")  # fmt: skip
    drawn, raining, fresh = _draw(aug, left, params)
    batch = left.shape[0]
    offset = torch.zeros(batch, 3)
    views = ({"offset": offset}, {"offset": offset + torch.tensor([baseline, 0.0, 0.0])})
    out = [
        _rain(aug, img, d, drawn, fresh, view, baseline)
        for img, d, view in zip((left, right), (depth, depth_right), views, strict=True)
    ]
    aug.last_views = {"rain": drawn.to_dict(), "raining": raining}
    keep = raining.to(left.device).view(-1, 1, 1, 1)
    return tuple(
        torch.where(keep, rained, img) for rained, img in zip(out, (left, right), strict=True)
    )


def rain_sequence(aug, clip: Tensor, depth: Tensor, interval: float, params) -> Tensor:
    """A ``(B, T, C, H, W)`` clip rained by drops that fall from frame to frame."""
    if clip.ndim != 5 or depth.ndim != 5 or depth.shape[:2] != clip.shape[:2]:
        raise ValueError(
            f"clip/depth: expected (B, T, C, H, W) and (B, T, 1, H, W), got {tuple(clip.shape)} "
            f"and {tuple(depth.shape)}"
        )
    if not (isinstance(interval, int | float) and interval > 0):
        raise ValueError(f"interval: expected seconds > 0, got {interval!r}")
    if aug.ranges["exposure"][1] > interval:
        raise ValueError(
            f"interval: expected at least the exposure ({aug.ranges['exposure'][1]} s), got "
            f"{interval!r}"
        )
    batch, frames = clip.shape[:2]
    drawn, raining, fresh = _draw(aug, clip[:, 0], params)
    out = []
    for k in range(frames):
        view = {"time": torch.full((batch,), k * interval)}
        out.append(_rain(aug, clip[:, k], depth[:, k], drawn, fresh, view, 0.0))
    aug.last_views = {"rain": drawn.to_dict(), "raining": raining}
    keep = raining.to(clip.device).view(-1, 1, 1, 1, 1)
    return torch.where(keep, torch.stack(out, 1), clip)
