"""DrivingStereo's weather subsets: real rain, fog, cloud and sun with LiDAR depth.

The official layout of the four weather sets (500 frames each, DrivingStereo, Yang et al., CVPR
2019), as their download unpacks them::

    ROOT/rainy/left-image-half-size/2018-08-17-09-45-58_2018-08-17-10-...jpg
    ROOT/rainy/depth-map-half-size/2018-08-17-09-45-58_2018-08-17-10-...png
    ROOT/foggy/..., ROOT/cloudy/..., ROOT/sunny/...   (and *-full-size/ folders)

Depth maps are uint16 PNGs of metres x 256, 0 where the LiDAR has no return, as KITTI's. Each
weather set is its own split: every frame of the folder, in name order (nothing else ships
with the official release). Frames are cropped to a multiple of 32 (the bottom rows, centred
columns, where the road is), so any depth network takes them; depth is capped at
`MAX_DEPTH` (80 m, as KITTI's protocol and the published DrivingStereo weather evaluations).
"""

from __future__ import annotations

from pathlib import Path

from kornia.io import ImageLoadType, load_image
from torch import Tensor
from torch.utils.data import Dataset

from depth.data.kitti import DEPTH_SCALE

__all__ = ["MAX_DEPTH", "WEATHERS", "DrivingStereoWeather"]

WEATHERS = ("rainy", "foggy", "cloudy", "sunny")
MAX_DEPTH = 80.0


class DrivingStereoWeather(Dataset):
    """One DrivingStereo weather set: ``(image (3, H, W) in [0, 1], depth (1, H, W) metres)``.

    Args:
        root: the folder holding ``rainy/``, ``foggy/``, ``cloudy/``, ``sunny/``.
        weather: one of `WEATHERS`.
        size: ``"half"`` (the 400x881 frames most evaluations use) or ``"full"``.

    Examples:
        >>> DrivingStereoWeather("/nowhere", "rainy")
        Traceback (most recent call last):
        ...
        ValueError: root: expected DrivingStereo's /nowhere/rainy/left-image-half-size/ with \
its frames, found no such folder
    """

    def __init__(self, root: str | Path, weather: str = "rainy", size: str = "half") -> None:
        if weather not in WEATHERS:
            raise ValueError(f"weather: expected one of {list(WEATHERS)}, got {weather!r}")
        if size not in ("half", "full"):
            raise ValueError(f"size: expected 'half' or 'full', got {size!r}")
        folder = Path(root) / weather
        images, depths = folder / f"left-image-{size}-size", folder / f"depth-map-{size}-size"
        for what in (images, depths):
            if not what.is_dir():
                raise ValueError(
                    f"root: expected DrivingStereo's {what}/ with its frames, found no such folder"
                )
        self.frames = sorted(p for p in images.iterdir() if p.suffix.lower() in (".jpg", ".png"))
        if not self.frames:
            raise ValueError(f"root: {images} holds no .jpg or .png frame")
        self.depths, self.weather = depths, weather

    def __len__(self) -> int:
        return len(self.frames)

    def __getitem__(self, index: int) -> tuple[Tensor, Tensor]:
        frame = self.frames[index]
        gt = self.depths / f"{frame.stem}.png"
        if not gt.is_file():
            raise FileNotFoundError(f"{gt}: the depth map of {frame.name} does not exist")
        image = load_image(frame, ImageLoadType.RGB32)
        depth = load_image(gt, ImageLoadType.UNCHANGED).float() / DEPTH_SCALE
        if depth.shape[0] != 1 or depth.shape[-2:] != image.shape[-2:]:
            raise ValueError(
                f"{gt}: expected one channel of size {tuple(image.shape[-2:])}, "
                f"got {tuple(depth.shape)}"
            )
        depth = depth.masked_fill(depth > MAX_DEPTH, 0.0)  # beyond the cap: not scored
        return _crop32(image), _crop32(depth)


def _crop32(x: Tensor) -> Tensor:
    """The bottom rows and centred columns, a multiple of 32 each."""
    height, width = x.shape[-2:]
    rows, cols = height // 32 * 32, width // 32 * 32
    left = (width - cols) // 2
    return x[..., height - rows :, left : left + cols].contiguous()
