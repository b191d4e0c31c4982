"""One field of drops across a rig and a clip: disparity f B / Z, tracks, replay, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import Tensor

from rainaug.physical.volume import advance, check_view
from rainaug.physics import (
    Camera,
    PhysicalRainAug,
    fall_speed,
    physical_rain,
    sample_drops,
    sample_physical,
)

H, W, B = 120, 400, 0.54


def drops_of(seed: int, rig_width: float = 0.0, **fixed):
    p = sample_physical(1, rain_rate=25.0, wind=1.5, generator=torch.Generator().manual_seed(seed),
                        **fixed)  # fmt: skip
    bounds = {"rain_rate": 25.0, "exposure": 0.002, "wind": 1.5, "speed_kmh": 0.0}
    cam = Camera().scaled_to(H, W)
    slices = sample_drops(p, cam, H, W, near=0.5, far=4.0, bounds=bounds | {"rig_width": rig_width})
    return p, cam, slices


def test_the_right_camera_sees_each_drop_at_its_own_disparity():
    p, cam, slices = drops_of(1, rig_width=B)
    moving = {"wind": p.wind.view(-1, 1), "speed": torch.zeros(1, 1)}
    view = check_view({"offset": torch.tensor([[B, 0.0, 0.0]])}, 1)
    right = advance(slices, moving, view, cam)
    for left, seen in zip(slices, right, strict=True):
        disparity = left["x"] - seen["x"]
        assert torch.allclose(disparity, cam.focal * B / left["z"], rtol=1e-4, atol=1e-3)
        assert torch.allclose(seen["y"], left["y"], atol=1e-3) and torch.equal(seen["z"], left["z"])


def test_a_drop_falls_and_drifts_by_the_laws_between_frames():
    p, cam, slices = drops_of(2)
    moving = {"wind": p.wind.view(-1, 1), "speed": torch.zeros(1, 1)}
    later = advance(slices, moving, check_view({"time": torch.tensor([0.002])}, 1), cam)
    for now, then in zip(slices, later, strict=True):
        fall = cam.focal * fall_speed(now["diameter"]) * 0.002 / now["z"]
        drift = cam.focal * float(p.wind) * 0.002 / now["z"]
        stayed = (then["y"] - now["y"] - fall).abs() < 1e-2  # not wrapped round the volume
        assert float(stayed.float().mean()) > 0.9
        drifted = ((then["x"] - now["x"] - drift).abs() < 1e-2)[stayed]
        assert float(drifted.float().mean()) > 0.95  # the rest wrapped round the volume's side


def shift_of_best_match(left: Tensor, right: Tensor) -> int:
    """The horizontal shift that best lines the right streak layer up with the left one."""
    a, b = left[0, 0].double().numpy(), right[0, 0].double().numpy()
    scores = [float((a[:, s:] * b[:, : W - s]).mean()) for s in range(0, W // 2)]
    return int(np.argmax(scores))


def test_matching_the_streak_layers_finds_the_drops_disparity():
    img, depth = torch.full((1, 3, H, W), 0.3), torch.full((1, 1, H, W), 30.0)
    cam = Camera().scaled_to(H, W)
    p = sample_physical(1, rain_rate=50.0, wind=0.0, generator=torch.Generator().manual_seed(3))
    bounds = {"rain_rate": 50.0, "exposure": 0.002, "wind": 0.0, "speed_kmh": 0.0}
    settings = {"near": 1.5, "far": 1.6, "bounds": bounds | {"rig_width": 0.2}}
    layers = [
        physical_rain(img, depth, p, cam, view={"offset": torch.tensor([[o, 0.0, 0.0]])},
                      return_layers=True, **settings)["streaks"]
        for o in (0.0, 0.2)
    ]  # fmt: skip
    expected = (cam.focal * 0.2 / 1.6, cam.focal * 0.2 / 1.5)  # f B / Z over the slice
    assert expected[0] - 2 <= shift_of_best_match(*layers) <= expected[1] + 2
    other = physical_rain(img, depth, p.__class__(**(p.to_dict() | {"seed": p.seed + 1})), cam,
                          return_layers=True, **settings)["streaks"]  # fmt: skip
    matched = shift_of_best_match(layers[0], other)  # independent draws: no such shift
    assert not expected[0] - 2 <= matched <= expected[1] + 2


def test_a_clip_replays_and_one_frame_is_the_single_image():
    aug = PhysicalRainAug(rain_rate=25.0, speed_kmh=(30, 60))
    clip, depth = torch.rand(2, 3, 3, 48, 160), torch.full((2, 3, 1, 48, 160), 15.0)
    rained = aug.sequence(clip, depth=depth)
    assert torch.equal(rained, aug.sequence(clip, depth=depth, params=aug.last_views))
    assert not torch.equal(rained[:, 0], rained[:, 1])  # the drops moved
    one = aug.sequence(clip[:, :1], depth=depth[:, :1])
    single = aug(clip[:, 0], params=aug.last_views["rain"], depth=depth[:, 0])
    assert torch.allclose(one[:, 0], single, atol=1e-5)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda a, x, d: a.stereo(x, x, depth=d, depth_right=d, baseline=0.0), "baseline"),
        (lambda a, x, d: a.stereo(x, x[..., :-1], depth=d, depth_right=d), "right"),
        (lambda a, x, d: a.sequence(x[:, None], depth=d[:, None], interval=0.0), "interval"),
        (lambda a, x, d: a.sequence(x[:, None], depth=d[:, None], interval=0.001), "interval"),
        (lambda a, x, d: a.sequence(x[:, None], depth=d), "clip/depth"),
    ],
)
def test_bad_views_name_the_argument(call, match):
    aug = PhysicalRainAug(rain_rate=10.0)
    img, depth = torch.rand(1, 3, 48, 160), torch.full((1, 1, 48, 160), 15.0)
    with pytest.raises((ValueError, TypeError), match=match):
        call(aug, img, depth)
    with pytest.raises(ValueError, match="view"):
        check_view({"time": torch.tensor([float("nan")])}, 1)


def yawed(angle: float, travel=(0.0, 0.0, 0.0)) -> Tensor:
    """The rig turned ``angle`` rad about its y axis (down), at ``travel`` m: a (1, 4, 4) pose."""
    c, s = np.cos(angle), np.sin(angle)
    pose = torch.eye(4)
    pose[:3, :3] = torch.tensor([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    pose[:3, 3] = torch.tensor(travel)
    return pose[None]


def test_a_pose_of_straight_travel_is_the_draws_own_speed():
    p, cam, slices = drops_of(3)
    moving = {"wind": p.wind.view(-1, 1), "speed": torch.full((1, 1), 10.0)}
    t = torch.tensor([0.1])
    by_speed = advance(slices, moving, check_view({"time": t}, 1), cam)
    posed = check_view({"time": t, "pose": yawed(0.0, (0.0, 0.0, 1.0))}, 1)
    by_pose = advance(slices, moving | {"speed": torch.zeros(1, 1)}, posed, cam)
    for a, b in zip(by_speed, by_pose, strict=True):
        assert torch.allclose(a["x"], b["x"], atol=1e-3) and torch.allclose(a["z"], b["z"])


def test_a_turning_rig_sees_world_fixed_drops_rotated():
    _, cam, slices = drops_of(4)
    cx, cy = cam.center()
    still = {"wind": torch.zeros(1, 1), "speed": torch.zeros(1, 1)}
    pose = yawed(0.05)  # turned right by 2.9 degrees
    turned = advance(slices, still, check_view({"pose": pose}, 1), cam)
    rotation = pose[0, :3, :3].double()
    for now, then in zip(slices, turned, strict=True):
        world = torch.stack(((now["x"] - cx) * now["z"] / cam.focal,
                             (now["y"] - cy) * now["z"] / cam.focal, now["z"]), -1)  # fmt: skip
        seen = world.double() @ rotation  # R^T X written out
        x = cx + cam.focal * seen[..., 0] / seen[..., 2]
        inside = (x > then["x_range"][0] + 1) & (x < then["x_range"][1] - 1)  # not folded
        inside &= (seen[..., 2] > now["plan"].near) & (seen[..., 2] < now["plan"].far)
        assert float(inside.float().mean()) > 0.5
        assert torch.allclose(then["x"].double()[inside], x[inside], atol=1e-2)
        assert torch.allclose(then["z"].double()[inside], seen[..., 2][inside], atol=1e-4)


def test_a_clip_with_poses_replays_and_its_first_frame_is_the_single_image():
    aug = PhysicalRainAug(rain_rate=25.0, speed_kmh=0.0)
    clip, depth = torch.rand(1, 3, 3, 48, 160), torch.full((1, 3, 1, 48, 160), 20.0)
    poses = torch.cat([yawed(0.02 * k, (0.0, 0.0, 1.0 * k)) for k in range(3)])[None]
    poses = yawed(0.3, (5.0, 0.0, 2.0)) @ poses  # any world frame: re-based on the first
    torch.manual_seed(0)
    rained = aug.sequence(clip, depth=depth, poses=poses)
    again = aug.sequence(clip, depth=depth, poses=poses, params=aug.last_views)
    assert torch.equal(rained, again)
    straight = aug.sequence(clip, depth=depth, params=aug.last_views)
    assert not torch.equal(rained[:, 1], straight[:, 1])  # the turn moved the drops
    single = aug(clip[:, 0], params=aug.last_views["rain"], depth=depth[:, 0])
    assert torch.allclose(rained[:, 0], single, atol=1e-5)


@pytest.mark.parametrize(
    ("poses", "message"),
    [
        (torch.eye(4).repeat(1, 2, 1, 1), r"poses: expected \(1, 3, 4, 4\)"),
        (torch.eye(4).repeat(1, 3, 1, 1) * 2, "poses: expected rigid"),
        (torch.full((1, 3, 4, 4), float("nan")), "poses: expected finite"),
    ],
)
def test_poses_that_are_not_rigid_or_do_not_match_the_clip_are_refused(poses, message):
    clip, depth = torch.rand(1, 3, 3, 48, 160), torch.full((1, 3, 1, 48, 160), 20.0)
    with pytest.raises((ValueError, TypeError), match=message):
        PhysicalRainAug(rain_rate=25.0).sequence(clip, depth=depth, poses=poses)


def test_the_far_grain_turns_with_the_rig():
    from rainaug.physical.volume import grain_shift

    cam = Camera().scaled_to(H, W)
    still = {"wind": torch.zeros(1, 1), "speed": torch.zeros(1, 1)}
    shift = grain_shift(check_view({"pose": yawed(0.05)}, 1), still, cam, far=4.0)
    # turned right by 0.05 rad: what lies straight ahead moves f tan(0.05) px to the left
    expected = torch.tensor([[-cam.focal * float(np.tan(0.05)), 0.0]])
    assert torch.allclose(shift, expected, atol=1e-3)
