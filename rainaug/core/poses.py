"""Camera poses: rigid 4x4 transforms, checked, re-based, and read from KITTI's files.

A pose maps a camera's coordinates (x right, y down, z forward, metres) to the world's:
``X_world = R X_cam + c``. A clip's poses are re-based on its first frame (`relative_to_first`),
so the world is the first camera's coordinates: gravity is +y there (a level first frame).

KITTI ships two kinds, both read here:

- odometry ``poses/NN.txt``: a 3x4 row-major matrix per line, camera 0 (left grey) of each
  frame in the first frame's camera 0 (`read_odometry_poses`);
- raw ``oxts/data/*.txt``: GPS/IMU latitude, longitude, altitude, roll, pitch, yaw per frame,
  turned into metres by the devkit's Mercator projection (``convertOxtsToPose.m``, scale from
  the first frame's latitude) and carried to the rectified colour camera 2 through
  ``calib_imu_to_velo.txt``, ``calib_velo_to_cam.txt`` and ``R_rect_00`` (`read_oxts_poses`).

Examples:
    >>> poses = torch.eye(4).repeat(3, 1, 1)
    >>> poses[:, 2, 3] = torch.tensor([5.0, 6.0, 7.0])
    >>> relative_to_first(check_poses(poses, "poses"))[:, 2, 3].tolist()
    [0.0, 1.0, 2.0]
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
from kornia.geometry.conversions import axis_angle_to_rotation_matrix
from torch import Tensor

from rainaug.core.camera import calib_entry, read_calib

EARTH_RADIUS = 6378137.0  # m, WGS84's equatorial radius, as the KITTI devkit uses
RIGID_TOLERANCE = 1e-3  # |R R^T - I| and |det R - 1| a float32 pose may be off by

__all__ = [
    "check_poses",
    "read_odometry_poses",
    "read_oxts_poses",
    "relative_to_first",
]


def check_poses(poses: object, name: str, leading: tuple[int, ...] | None = None) -> Tensor:
    """``poses`` as a float64 ``(..., 4, 4)`` tensor, refused by ``name`` unless rigid.

    Rigid: finite, last row ``[0, 0, 0, 1]``, rotation orthonormal with determinant +1 (to
    `RIGID_TOLERANCE`). ``leading``: the expected shape before ``(4, 4)``.
    """
    if not isinstance(poses, Tensor):
        kind = type(poses).__name__
        raise TypeError(f"{name}: expected a (..., 4, 4) tensor of poses, got {kind}")
    want = "(..., 4, 4)" if leading is None else str((*leading, 4, 4))
    if poses.shape[-2:] != (4, 4) or (leading is not None and poses.shape[:-2] != leading):
        raise ValueError(f"{name}: expected {want} rigid transforms, got {tuple(poses.shape)}")
    poses = poses.detach().to(torch.float64)
    if not bool(poses.isfinite().all()):
        raise ValueError(f"{name}: expected finite poses, got NaN or inf")
    rotation = poses[..., :3, :3]
    bottom = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=torch.float64, device=poses.device)
    orthonormal = (rotation @ rotation.transpose(-1, -2) - torch.eye(3, device=poses.device)).abs()
    rigid = (
        (poses[..., 3, :] - bottom).abs().amax(-1).le(RIGID_TOLERANCE)
        & orthonormal.flatten(-2).amax(-1).le(RIGID_TOLERANCE)
        & (torch.linalg.det(rotation) - 1).abs().le(RIGID_TOLERANCE)
    )
    if not bool(rigid.all()):
        first = tuple(int(i) for i in (~rigid).nonzero()[0])
        raise ValueError(
            f"{name}: expected rigid 4x4 transforms (orthonormal rotation, det +1, last row "
            f"0 0 0 1), got pose {first}: {poses[first].tolist()}"
        )
    return poses


def relative_to_first(poses: Tensor) -> Tensor:
    """``(..., T, 4, 4)`` poses in the first frame's camera coordinates: ``P_0^-1 P_t``."""
    first = poses[..., :1, :, :]
    return torch.linalg.solve(first, poses)


def read_odometry_poses(path: str | Path) -> Tensor:
    """KITTI odometry ``poses/NN.txt``: ``(T, 4, 4)`` float64, camera 0 in the first frame's."""
    rows = []
    for number, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip():
            continue
        values = line.split()
        if len(values) != 12:
            raise ValueError(f"{path}: line {number}: expected 12 numbers, got {len(values)}")
        rows.append([float(v) for v in values])
    if not rows:
        raise ValueError(f"{path}: expected one 3x4 pose per line, got none")
    top = torch.tensor(rows, dtype=torch.float64).view(-1, 3, 4)
    bottom = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=torch.float64).expand(len(rows), 1, 4)
    return check_poses(torch.cat((top, bottom), 1), str(path))


def _rotation(roll: float, pitch: float, yaw: float) -> Tensor:
    """The devkit's ``Rz(yaw) Ry(pitch) Rx(roll)`` (IMU to the local east-north-up frame)."""
    axes = torch.tensor([[0, 0, yaw], [0, pitch, 0], [roll, 0, 0]], dtype=torch.float64)
    rz, ry, rx = axis_angle_to_rotation_matrix(axes)
    return rz @ ry @ rx


def _rigid(rotation: Tensor, translation) -> Tensor:
    pose = torch.eye(4, dtype=torch.float64)
    pose[:3, :3], pose[:3, 3] = rotation, torch.as_tensor(translation, dtype=torch.float64)
    return pose


def _imu_to_camera2(calib_dir: Path) -> Tensor:
    """4x4 from the IMU to the rectified colour camera 2 (``calib_*.txt`` of a KITTI date)."""
    transforms = []
    for name in ("calib_imu_to_velo.txt", "calib_velo_to_cam.txt"):
        file = calib_dir / name
        entries = read_calib(file)
        rotation = torch.tensor(calib_entry(entries, "R", 9, file), dtype=torch.float64)
        transforms.append(_rigid(rotation.view(3, 3), calib_entry(entries, "T", 3, file)))
    cam_to_cam = calib_dir / "calib_cam_to_cam.txt"
    entries = read_calib(cam_to_cam)
    rect = torch.tensor(calib_entry(entries, "R_rect_00", 9, cam_to_cam), dtype=torch.float64)
    projection = calib_entry(entries, "P_rect_02", 12, cam_to_cam)
    # the rectified camera 2 sits P[0, 3] / P[0, 0] metres along x of rectified camera 0
    to_camera2 = _rigid(torch.eye(3, dtype=torch.float64), [projection[3] / projection[0], 0, 0])
    imu_to_velo, velo_to_cam0 = transforms
    return to_camera2 @ _rigid(rect.view(3, 3), [0, 0, 0]) @ velo_to_cam0 @ imu_to_velo


def read_oxts_poses(drive: str | Path, calib_dir: str | Path | None = None) -> Tensor:
    """A KITTI raw drive's camera-2 poses from its ``oxts/data``: ``(T, 4, 4)``, first = I.

    ``drive``: the ``..._sync`` folder; ``calib_dir``: its date folder's calibration (default:
    the drive's parent, as KITTI unpacks).
    """
    drive = Path(drive)
    calib = drive.parent if calib_dir is None else Path(calib_dir)
    files = sorted((drive / "oxts" / "data").glob("*.txt"))
    if not files:
        raise ValueError(f"drive: expected oxts/data/*.txt under {drive}, found none")
    imu_to_cam = _imu_to_camera2(calib)
    scale, poses = None, []
    for file in files:
        values = [float(v) for v in file.read_text().split()]
        if len(values) < 6:
            raise ValueError(f"{file}: expected lat lon alt roll pitch yaw ..., got {values}")
        lat, lon, alt, roll, pitch, yaw = values[:6]
        scale = math.cos(math.radians(lat)) if scale is None else scale
        east = scale * EARTH_RADIUS * math.radians(lon)
        north = scale * EARTH_RADIUS * math.log(math.tan(math.radians(90 + lat) / 2))
        imu = _rigid(_rotation(roll, pitch, yaw), [east, north, alt])
        poses.append(imu @ torch.linalg.inv(imu_to_cam))  # camera 2 in the local frame
    return relative_to_first(check_poses(torch.stack(poses), str(drive / "oxts")))
