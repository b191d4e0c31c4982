"""A stereo pair and a clip rained by one field of drops (`rainaug.physical.volume`).

`PhysicalRainAug.stereo` and `PhysicalRainAug.sequence` call these: one draw per sample, every
view rendered from it, so the right view's streaks are the left view's drops at their own
disparity and consecutive frames show the same drops falling.
"""

from __future__ import annotations

import torch
from torch import Tensor

from rainaug.core.poses import check_poses, relative_to_first
from rainaug.physical.params import PhysicalRainParams
from rainaug.physical.render import physical_rain, render


def _draw(aug, images: Tensor, params: dict | None):
    """The batch's draw and which samples rain (or the given ``params``'), and whether fresh."""
    if params is not None:
        return PhysicalRainParams.from_dict(params["rain"]), params["raining"], False
    drawn = aug._param_generator(tuple(images.shape), aug.same_on_batch)
    raining = torch.rand(images.shape[0]) < aug.p  # probability p per sample
    return PhysicalRainParams.from_dict(drawn), raining, True


def _repeat(drawn: PhysicalRainParams, times: int) -> PhysicalRainParams:
    """Each sample's draw for ``times`` views in a row (the same seed: the same drops)."""
    return PhysicalRainParams(**{k: v.repeat_interleave(times) for k, v in drawn.to_dict().items()})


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
    # both views in one batch, sample by sample: left, right, left, right, ...
    pair, depths = torch.stack((left, right), 1), torch.stack((depth, depth_right), 1)
    offset = torch.tensor([[0.0, 0.0, 0.0], [baseline, 0.0, 0.0]]).repeat(left.shape[0], 1)
    out = _rain(aug, pair.flatten(0, 1), depths.flatten(0, 1), _repeat(drawn, 2), fresh,
                {"offset": offset}, baseline).view_as(pair)  # fmt: skip
    aug.last_views = {"rain": drawn.to_dict(), "raining": raining}
    out = torch.where(raining.to(left.device).view(-1, 1, 1, 1, 1), out, pair)
    return out[:, 0], out[:, 1]


def rain_sequence(aug, clip: Tensor, depth: Tensor, interval: float, params, poses=None) -> Tensor:
    """A ``(B, T, C, H, W)`` clip rained by drops that fall from frame to frame.

    ``poses``: ``(B, T, 4, 4)`` camera-to-world, any world (re-based on each clip's first frame).
    """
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
    # every frame a sample of one batch: the draw repeated, each at its own time
    view = {"time": (torch.arange(frames) * interval).repeat(batch)}
    if poses is not None:
        poses = check_poses(poses, "poses", (batch, frames))
        view["pose"] = relative_to_first(poses).flatten(0, 1).to(torch.float32)
    out = _rain(aug, clip.flatten(0, 1), depth.flatten(0, 1), _repeat(drawn, frames), fresh,
                view, 0.0).view_as(clip)  # fmt: skip
    aug.last_views = {"rain": drawn.to_dict(), "raining": raining}
    return torch.where(raining.to(clip.device).view(-1, 1, 1, 1, 1), out, clip)
