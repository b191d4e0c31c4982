"""KITTI raw drives rained as one field of drops: ``rainaug synth --sequence``.

A drive (``<date>/<date>_drive_NNNN_sync``) is one draw of physical rain: its seed comes from
the run's seed and the drive's path, so every frame of it, left (``image_02``) and right
(``image_03``), is a view of the same drops (`rainaug.physical.volume`). Frame ``k`` is seen at
``k x FRAME_INTERVAL`` seconds from where the drive's ``oxts`` put camera 2
(`rainaug.core.poses.read_oxts_poses`); camera 3 sits the calibration's baseline to its right
(`rainaug.Camera.kitti_baseline`). The draw's speed is the drive's median speed (it sizes and
draws each streak within the 2 ms exposure); the poses move the rig between frames. Each frame
depends on the seed, the drive and its index only, so a run batches, resumes and shards (by
drive) to the same bytes.

Examples:
    >>> drive_of("2011_09_26/2011_09_26_drive_0001_sync/image_03/data/0000000007.png")
    ('2011_09_26/2011_09_26_drive_0001_sync', 'image_03', 7)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import torch
from torch import Tensor

from rainaug.core.camera import Camera
from rainaug.core.poses import read_oxts_poses
from rainaug.core.seeds import derive_seed
from rainaug.physical.params import WET_ROAD
from rainaug.physics import PhysicalRainParams, sample_physical

FRAME_INTERVAL = 0.1  # s: KITTI raw records at 10 Hz (its timestamps jitter by ~1 ms)
CAMERAS = ("image_02", "image_03")  # the rectified colour pair: left, right

__all__ = [
    "FRAME_INTERVAL",
    "Drive",
    "drive_chunks",
    "drive_frames",
    "drive_inputs",
    "drive_of",
    "load_drive",
]


def drive_of(relative: str) -> tuple[str, str, int]:
    """``(drive, camera, frame index)`` of a frame's path ``<drive>/image_0N/data/K.png``."""
    path = PurePosixPath(relative)
    if len(path.parts) < 4 or path.parts[-2] != "data" or path.parts[-3] not in CAMERAS:
        raise ValueError(f"--sequence: expected <drive>/image_0[23]/data/K.png, got {relative}")
    if not path.stem.isdigit():
        raise ValueError(f"--sequence: expected a frame number as the file name, got {relative}")
    return str(path.parents[2]), path.parts[-3], int(path.stem)


def drive_frames(images: list[str], shard: int, shards: int) -> list[str]:
    """The frames of the shard's drives (every ``shards``-th drive from the ``shard``-th).

    Sorted by drive, then frame, left before right; images outside a drive's colour cameras
    (grey cameras, velodyne previews) are left out.
    """
    frames = [name for name in images if _is_colour_frame(name)]
    if not frames:
        raise ValueError("--sequence: expected KITTI raw drives (<drive>/image_02/data/*.png)")
    drives = sorted({drive_of(name)[0] for name in frames})
    ours = set(drives[shard - 1 :: shards])
    ordered = sorted(frames, key=lambda name: _frame_order(drive_of(name)))
    return [name for name in ordered if drive_of(name)[0] in ours]


def _frame_order(key: tuple[str, str, int]) -> tuple[str, int, str]:
    drive, camera, index = key
    return drive, index, camera


def drive_chunks(frames: list[str], batch: int) -> list[list[str]]:
    """``batch``-sized slices of each drive's frames: a chunk never spans two drives."""
    drives: dict[str, list[str]] = {}
    for name in frames:
        drives.setdefault(drive_of(name)[0], []).append(name)
    return [part[i : i + batch] for part in drives.values() for i in range(0, len(part), batch)]


def drive_inputs(names: list[str], src, seed: int, rain_rate, wet: bool, calib, loaded: dict):
    """A chunk's params, camera, views, bounds and noise seeds (its frames share one drive).

    ``loaded`` caches each drive's `Drive` (its oxts and calibration are read once a run).
    """
    keys = [drive_of(name) for name in names]
    drive_name = keys[0][0]
    if drive_name not in loaded:
        loaded[drive_name] = load_drive(src, drive_name, seed, rain_rate, wet, calib)
    drive = loaded[drive_name]
    views = [drive.view(camera, index) for _, camera, index in keys]
    view = {key: torch.stack([v[key] for v in views]) for key in views[0]}
    noise = torch.tensor([derive_seed(seed, name) for name in names])  # new in every frame
    params = PhysicalRainParams.cat([drive.params] * len(names))
    return params, drive.camera, view, drive.bounds(), noise


def _is_colour_frame(name: str) -> bool:
    parts = PurePosixPath(name).parts
    return len(parts) >= 4 and parts[-2] == "data" and parts[-3] in CAMERAS


@dataclass(frozen=True)
class Drive:
    """One drive's rain: its camera, baseline, camera-2 poses and the draw all frames share."""

    camera: Camera
    baseline: float
    poses: Tensor  # (T, 4, 4) camera 2 in the first frame's, float64
    params: PhysicalRainParams  # one draw

    def bounds(self) -> dict[str, float]:
        """The static bounds of every view of this drive (the drop counts, the right camera)."""
        p = {k: float(v[0]) for k, v in self.params.to_dict().items()}
        return {
            "rain_rate": p["rain_rate"],
            "exposure": p["exposure"],
            "wind": abs(p["wind"]),
            "speed_kmh": p["speed_kmh"],
            "wetness": p["wetness"],
            "rig_width": self.baseline,
        }

    def view(self, camera: str, index: int) -> dict[str, Tensor]:
        """One frame's view: its time, the rig's pose, the camera's offset in the rig."""
        if index >= self.poses.shape[0]:
            count = self.poses.shape[0]
            raise ValueError(f"oxts: frame {index} has no pose ({count} in oxts/data)")
        offset = [self.baseline if camera == CAMERAS[1] else 0.0, 0.0, 0.0]
        return {
            "time": torch.tensor(index * FRAME_INTERVAL),
            "pose": self.poses[index].to(torch.float32),
            "offset": torch.tensor(offset),
        }


def load_drive(src: Path, drive: str, seed: int, rain_rate, wet: bool, calib=None) -> Drive:
    """A drive's rain: calibration from ``calib`` or its date folder, oxts poses, one draw."""
    folder = Path(src) / drive
    calib = folder.parent / "calib_cam_to_cam.txt" if calib is None else Path(calib)
    camera = Camera.from_kitti_calib(calib)
    poses = read_oxts_poses(folder, calib.parent)
    steps = (poses[1:, :3, 3] - poses[:-1, :3, 3]).norm(dim=-1)
    speed_kmh = float(steps.median()) / FRAME_INTERVAL * 3.6 if len(steps) else 0.0
    generator = torch.Generator().manual_seed(derive_seed(seed, drive))
    road = WET_ROAD if wet else {}
    params = sample_physical(1, rain_rate, camera=camera, generator=generator,
                             speed_kmh=round(speed_kmh, 3), **road)  # fmt: skip
    return Drive(camera, Camera.kitti_baseline(calib), poses, params)
