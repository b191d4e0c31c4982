"""Poses: the rigid check, re-basing, KITTI odometry and oxts files against the devkit's maths."""

from __future__ import annotations

import math

import pytest
import torch

from rainaug.core.poses import (
    EARTH_RADIUS,
    check_poses,
    read_odometry_poses,
    read_oxts_poses,
    relative_to_first,
)


def yaw_pose(angle: float, x: float, z: float) -> torch.Tensor:
    c, s = math.cos(angle), math.sin(angle)
    pose = torch.eye(4, dtype=torch.float64)
    pose[:3, :3] = torch.tensor([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=torch.float64)
    pose[0, 3], pose[2, 3] = x, z
    return pose


def test_relative_to_first_is_the_first_inverse_times_each():
    poses = torch.stack([yaw_pose(0.1, 3.0, 1.0), yaw_pose(0.3, 4.0, 2.0)])
    rebased = relative_to_first(poses)
    assert torch.allclose(rebased[0], torch.eye(4, dtype=torch.float64))
    assert torch.allclose(rebased[1], torch.linalg.inv(poses[0]) @ poses[1])


@pytest.mark.parametrize(
    ("poses", "message"),
    [
        (torch.eye(3), r"expected \(..., 4, 4\)"),
        (torch.eye(4) * 1.5, "rigid"),
        (torch.diag(torch.tensor([1.0, 1.0, -1.0, 1.0])), "rigid"),  # a mirror: det -1
        (torch.eye(4).index_fill(0, torch.tensor([3]), 0.5), "rigid"),
        (torch.eye(4) * float("nan"), "finite"),
        ([[1.0]], "tensor"),
    ],
)
def test_poses_that_are_not_rigid_are_refused_by_name(poses, message):
    with pytest.raises((ValueError, TypeError), match=f"poses: .*{message}"):
        check_poses(poses, "poses")


def test_odometry_poses_are_read_as_twelve_numbers_a_line(tmp_path):
    poses = torch.stack([yaw_pose(0.0, 0.0, 0.0), yaw_pose(0.2, 0.5, 3.0)])
    lines = [" ".join(f"{v:.9e}" for v in pose[:3].flatten().tolist()) for pose in poses]
    (tmp_path / "00.txt").write_text("\n".join(lines) + "\n")
    assert torch.allclose(read_odometry_poses(tmp_path / "00.txt"), poses)
    (tmp_path / "bad.txt").write_text("1 2 3\n")
    with pytest.raises(ValueError, match="line 1: expected 12 numbers"):
        read_odometry_poses(tmp_path / "bad.txt")


def write_drive(root, frames):
    """A KITTI date folder with calibration (velodyne axes, IMU = velodyne) and a drive's oxts."""
    date = root / "2011_09_26"
    drive = date / "2011_09_26_drive_0001_sync"
    (drive / "oxts" / "data").mkdir(parents=True)
    (date / "calib_imu_to_velo.txt").write_text("R: 1 0 0 0 1 0 0 0 1\nT: 0 0 0\n")
    # camera x = -velodyne y, y = -z, z = x (the cameras look along the velodyne's x)
    (date / "calib_velo_to_cam.txt").write_text("R: 0 -1 0 0 0 -1 1 0 0\nT: 0 0 0\n")
    (date / "calib_cam_to_cam.txt").write_text(
        "R_rect_00: 1 0 0 0 1 0 0 0 1\nP_rect_02: 700 0 600 0 0 700 170 0 0 0 1 0\n"
    )
    for k, (lat, lon, yaw) in enumerate(frames):
        values = [lat, lon, 100.0, 0.0, 0.0, yaw] + [0.0] * 24
        (drive / "oxts" / "data" / f"{k:010d}.txt").write_text(" ".join(map(str, values)))
    return drive


def test_oxts_poses_follow_the_devkit_driving_east_then_turning_left(tmp_path):
    lat, lon = 49.0, 8.4
    metres_per_degree = math.cos(math.radians(lat)) * EARTH_RADIUS * math.pi / 180
    ten_metres = 10.0 / metres_per_degree
    drive = write_drive(tmp_path, [(lat, lon, 0.0), (lat, lon + ten_metres, 0.3)])
    poses = read_oxts_poses(drive)
    assert poses.shape == (2, 4, 4) and torch.allclose(poses[0], torch.eye(4, dtype=torch.float64))
    # heading east (yaw 0 = IMU x east): the camera moved 10 m along its own z
    assert torch.allclose(poses[1, :3, 3], torch.tensor([0.0, 0.0, 10.0], dtype=torch.float64),
                          atol=1e-6)  # fmt: skip
    # then turned left (yaw +0.3 about up): its forward axis swings to -x of the first camera
    forward = poses[1, :3, 2]
    expected = torch.tensor([-math.sin(0.3), 0.0, math.cos(0.3)], dtype=torch.float64)
    assert torch.allclose(forward, expected, atol=1e-9)


def test_a_drive_without_oxts_or_calibration_is_refused(tmp_path):
    with pytest.raises(ValueError, match="drive: expected oxts/data"):
        read_oxts_poses(tmp_path)
    drive = write_drive(tmp_path, [(49.0, 8.4, 0.0)])
    (drive.parent / "calib_velo_to_cam.txt").write_text("R: 1 0 0\n")
    with pytest.raises(ValueError, match="expected 9 values in R"):
        read_oxts_poses(drive)
