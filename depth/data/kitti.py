"""KITTIDepth: the KITTI Eigen split as laid out by BTS/LapDepth (raw images + annotated depth).

Split files hold one ``rgb_path gt_path focal`` line per sample: the RGB path is relative to the
raw root, the ground truth (uint16 PNG, metres * 256, 0 = no measurement) to the annotated root.
Lines whose ground truth is ``None`` have no depth and are skipped.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from kornia.geometry.transform import rotate
from kornia.io import ImageLoadType, load_image
from torch import Tensor
from torch.utils.data import Dataset

KB_CROP = (352, 1216)  # the KITTI benchmark crop: bottom 352 rows, centred 1216 columns
TRAIN_CROP = (352, 704)  # LapDepth / BTS training crop
DEPTH_SCALE = 256.0  # KITTI depth PNGs store metres * 256
MAX_ROTATION_DEG = 1.0
JITTER = {"gamma": (0.9, 1.1), "brightness": (0.9, 1.1), "colour": (0.9, 1.1)}  # BTS's KITTI ranges


@dataclass(frozen=True)
class SplitEntry:
    """One line of a split file."""

    rgb: Path
    gt: Path
    focal: float
    line: int
    text: str


def read_split(
    split_file: str | Path, raw_root: str | Path, gt_root: str | Path
) -> list[SplitEntry]:
    """Parse a split file, skipping lines without ground truth; an empty result raises."""
    split_file = Path(split_file)
    if not split_file.is_file():
        raise FileNotFoundError(f"split_file: no file at {split_file}")
    entries = []
    for number, text in enumerate(split_file.read_text().splitlines(), start=1):
        fields = text.split()
        if not fields:
            continue
        if len(fields) != 3:
            raise ValueError(
                f"{split_file}:{number}: expected 'rgb_path gt_path focal', got {text!r}"
            )
        rgb, gt, focal = fields
        if gt == "None":
            continue
        entries.append(
            SplitEntry(Path(raw_root) / rgb, Path(gt_root) / gt, float(focal), number, text)
        )
    if not entries:
        raise ValueError(f"split_file: {split_file} has no line with ground truth")
    return entries


def kb_crop(x: Tensor) -> Tensor:
    """The KITTI benchmark crop: ``top = H - 352``, ``left = (W - 1216) // 2``."""
    height, width = x.shape[-2:]
    if height < KB_CROP[0] or width < KB_CROP[1]:
        raise ValueError(f"image: expected at least {KB_CROP}, got {(height, width)}")
    top, left = height - KB_CROP[0], (width - KB_CROP[1]) // 2
    return x[..., top : top + KB_CROP[0], left : left + KB_CROP[1]]


class KITTIDepth(Dataset):
    """KITTI Eigen split: ``(image (3, H, W) in [0, 1], depth (1, H, W) in metres, 0 = invalid)``.

    ``mode="eval"`` gives the KB crop (352 x 1216). ``mode="train"`` adds a random 352 x 704
    crop, horizontal flip, a rotation of up to 1 degree, and gamma/brightness/colour jitter.

    Args:
        raw_root: folder the RGB paths are relative to.
        gt_root: folder the ground-truth paths are relative to.
        split_file: the list of samples.
        mode: ``"train"`` or ``"eval"``.
        crop: training crop size.
    """

    def __init__(
        self,
        raw_root: str | Path,
        gt_root: str | Path,
        split_file: str | Path,
        mode: str = "train",
        crop: tuple[int, int] = TRAIN_CROP,
    ):
        if mode not in ("train", "eval"):
            raise ValueError(f"mode: expected 'train' or 'eval', got {mode!r}")
        self.entries = read_split(split_file, raw_root, gt_root)
        self.mode, self.crop = mode, crop

    def __len__(self) -> int:
        return len(self.entries)

    def load(self, entry: SplitEntry) -> tuple[Tensor, Tensor]:
        """The KB-cropped image and depth of one entry; a missing file names the list line."""
        for path in (entry.rgb, entry.gt):
            if not path.is_file():
                raise FileNotFoundError(
                    f"{path} (split line {entry.line}: {entry.text!r}) does not exist"
                )
        image = load_image(entry.rgb, ImageLoadType.RGB32)
        depth = load_image(entry.gt, ImageLoadType.UNCHANGED).float() / DEPTH_SCALE
        if depth.shape[0] != 1 or depth.shape[-2:] != image.shape[-2:]:
            raise ValueError(
                f"{entry.gt}: expected one channel of size {tuple(image.shape[-2:])}, "
                f"got {tuple(depth.shape)}"
            )
        return kb_crop(image), kb_crop(depth)

    def __getitem__(self, index: int) -> tuple[Tensor, Tensor]:
        image, depth = self.load(self.entries[index])
        if self.mode == "train":
            image, depth = self.augment(image, depth)
        return image.contiguous(), depth.contiguous()

    def augment(self, image: Tensor, depth: Tensor) -> tuple[Tensor, Tensor]:
        """Random crop, flip, small rotation and photometric jitter (global torch RNG)."""
        height, width = self.crop
        top = int(torch.randint(0, image.shape[-2] - height + 1, ()))
        left = int(torch.randint(0, image.shape[-1] - width + 1, ()))
        image, depth = (
            image[:, top : top + height, left : left + width],
            depth[:, top : top + height, left : left + width],
        )
        if torch.rand(()) < 0.5:
            image, depth = image.flip(-1), depth.flip(-1)
        angle = (2 * torch.rand(1) - 1) * MAX_ROTATION_DEG
        image = rotate(image[None], angle, mode="bilinear")[0]
        depth = rotate(depth[None], angle, mode="nearest")[0]  # never blend depths across edges
        return _jitter(image), depth


def _uniform(low: float, high: float, *shape: int) -> Tensor:
    return low + (high - low) * torch.rand(shape)


def _jitter(image: Tensor) -> Tensor:
    gamma = float(_uniform(*JITTER["gamma"]))
    image = image.clamp_min(0) ** gamma * float(_uniform(*JITTER["brightness"]))
    image = image * _uniform(*JITTER["colour"], 3).view(3, 1, 1)
    return image.clamp(0, 1)


__all__ = ["KB_CROP", "TRAIN_CROP", "KITTIDepth", "SplitEntry", "kb_crop", "read_split"]
