"""LaneScenes clips: consecutive frames warp onto each other with their depth and positions."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from depth.data import LaneScenes
from depth.data.scenes import camera_intrinsics


def warp_back(frame0, depth1, moved, size):
    """Frame 0 seen from frame 1's pixels (pinhole, the camera translated by ``moved`` m)."""
    height, width = size
    focal, cy, cx = camera_intrinsics(height, width, None)
    v, u = torch.meshgrid(torch.arange(height * 1.0), torch.arange(width * 1.0), indexing="ij")
    z1 = depth1[:, 0]
    x0 = (u - cx) / focal * z1 + moved[:, 0].view(-1, 1, 1)
    y0 = (v - cy) / focal * z1 + moved[:, 1].view(-1, 1, 1)
    z0 = z1 + moved[:, 2].view(-1, 1, 1)
    grid = torch.stack(((cx + focal * x0 / z0 + 0.5) / width * 2 - 1,
                        (cy + focal * y0 / z0 + 0.5) / height * 2 - 1), -1)  # fmt: skip
    inside = (grid.abs() < 1).all(-1)
    return F.grid_sample(frame0, grid, align_corners=False), inside, z0


def test_consecutive_frames_agree_through_the_true_depth_and_motion():
    scenes = LaneScenes(3, size=(96, 320))
    clip, depth, position = scenes.sequence([0, 1, 2], frames=2, speed_kmh=36.0, interval=0.1)
    assert torch.allclose(position[:, 1].norm(dim=-1), torch.full((3,), 1.0))  # 10 m/s x 0.1 s
    seen, inside, z0 = warp_back(clip[:, 0], depth[:, 1], position[:, 1], (96, 320))
    valid = inside & (depth[:, 1, 0] > 0)
    error = (seen - clip[:, 1]).abs().mean(1)[valid]
    still = (clip[:, 0] - clip[:, 1]).abs().mean(1)[valid]
    assert float(error.median()) < 0.02 and float(error.mean()) < 0.5 * float(still.mean())
    depth0, _, _ = warp_back(depth[:, 0], depth[:, 1], position[:, 1], (96, 320))
    agree = ((depth0[:, 0] - z0).abs() / z0)[valid & (depth0[:, 0] > 0)]
    assert float(agree.median()) < 0.01  # the same world, one metre on
    first = scenes.batch([0, 1, 2])
    assert torch.equal(clip[:, 0], first[0]) and torch.equal(depth[:, 0], first[1])


def test_a_stereo_pair_agrees_through_the_disparity_of_its_depth():
    scenes = LaneScenes(3, size=(96, 320))
    left, right, depth, depth_right = scenes.stereo([0, 1, 2], baseline=0.54)
    focal, _, _ = camera_intrinsics(96, 320, None)
    # the right view seen from the left pixels: x_right = x_left - f B / Z
    z = depth[:, 0]
    v, u = torch.meshgrid(torch.arange(96.0), torch.arange(320.0), indexing="ij")
    x = u - focal * 0.54 / z.clamp_min(1e-3)
    grid = torch.stack(((x + 0.5) / 320 * 2 - 1, ((v + 0.5) / 96 * 2 - 1).expand_as(x)), -1)
    seen = F.grid_sample(right, grid, align_corners=False)
    valid = (grid.abs() < 1).all(-1) & (z > 0)
    error = (seen - left).abs().mean(1)[valid]
    still = (right - left).abs().mean(1)[valid]
    assert float(error.median()) < 0.02 and float(error.mean()) < 0.5 * float(still.mean())
    z_right = F.grid_sample(depth_right, grid, mode="nearest", align_corners=False)[:, 0]
    agree = ((z_right - z).abs() / z)[valid & (z_right > 0)]
    assert float(agree.median()) < 0.01  # a rectified rig: the same depth, shifted
    assert torch.equal(left, scenes.batch([0, 1, 2])[0])
    with pytest.raises(ValueError, match="baseline"):
        scenes.stereo([0], baseline=0.0)
