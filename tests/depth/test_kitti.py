"""KITTIDepth on a tiny fake KITTI tree of real PNG files."""

from pathlib import Path

import pytest
import torch
from kornia.io import write_image
from torch.utils.data import DataLoader

from depth.data import KITTIDepth
from depth.data.kitti import KB_CROP

HEIGHT, WIDTH = 375, 1242


def make_tree(root: Path, samples: int = 3) -> tuple[Path, Path, Path]:
    raw, gt = root / "raw", root / "gt"
    lines = []
    g = torch.Generator().manual_seed(0)
    for i in range(samples):
        rgb_rel = f"2011_09_26/2011_09_26_drive_0001_sync/image_02/data/{i:010d}.png"
        gt_rel = f"2011_09_26_drive_0001_sync/proj_depth/groundtruth/image_02/{i:010d}.png"
        (raw / rgb_rel).parent.mkdir(parents=True, exist_ok=True)
        (gt / gt_rel).parent.mkdir(parents=True, exist_ok=True)
        write_image(
            raw / rgb_rel, (torch.rand(3, HEIGHT, WIDTH, generator=g) * 255).to(torch.uint8)
        )
        depth = (torch.rand(1, HEIGHT, WIDTH, generator=g) * 80 * 256).to(torch.int32)
        depth[torch.rand(1, HEIGHT, WIDTH, generator=g) < 0.8] = 0  # sparse, like LiDAR
        write_image(gt / gt_rel, depth.to(torch.uint16))
        lines.append(f"{rgb_rel} {gt_rel} 721.5377")
    lines.insert(
        1, "2011_09_26/2011_09_26_drive_0001_sync/image_02/data/0000000099.png None 721.5377"
    )
    split = root / "split.txt"
    split.write_text("\n".join(lines) + "\n")
    return raw, gt, split


def test_eval_mode_kb_crop_and_depth_scale(tmp_path):
    raw, gt, split = make_tree(tmp_path)
    dataset = KITTIDepth(raw, gt, split, mode="eval")
    assert len(dataset) == 3  # the "None" line is skipped
    image, depth = dataset[0]
    assert image.shape == (3, *KB_CROP) and depth.shape == (1, *KB_CROP)
    assert image.dtype == torch.float32 and 0 <= image.min() and image.max() <= 1
    from kornia.io import ImageLoadType, load_image

    full = load_image(dataset.entries[0].gt, ImageLoadType.UNCHANGED).float() / 256
    top, left = HEIGHT - 352, (WIDTH - 1216) // 2
    torch.testing.assert_close(depth, full[:, top : top + 352, left : left + 1216])


def test_train_mode_augments(tmp_path):
    raw, gt, split = make_tree(tmp_path)
    dataset = KITTIDepth(raw, gt, split, mode="train")
    torch.manual_seed(0)
    image, depth = dataset[1]
    assert image.shape == (3, 352, 704) and depth.shape == (1, 352, 704)
    assert 0 <= image.min() and image.max() <= 1
    original = dataset.load(dataset.entries[1])[1]
    values = set(torch.unique(original).tolist())
    assert set(torch.unique(depth).tolist()) <= values  # nearest rotation never invents depths
    batch = next(iter(DataLoader(dataset, batch_size=2, num_workers=2)))
    assert batch[0].shape == (2, 3, 352, 704)


def test_missing_file_names_the_line(tmp_path):
    raw, gt, split = make_tree(tmp_path)
    dataset = KITTIDepth(raw, gt, split, mode="eval")
    dataset.entries[2].rgb.unlink()
    with pytest.raises(FileNotFoundError, match="split line 4"):
        dataset[2]


def test_bad_split_files(tmp_path):
    empty = tmp_path / "empty.txt"
    empty.write_text("\n")
    with pytest.raises(ValueError, match="no line"):
        KITTIDepth(tmp_path, tmp_path, empty)
    only_none = tmp_path / "none.txt"
    only_none.write_text("a.png None 721.5\n")
    with pytest.raises(ValueError, match="no line"):
        KITTIDepth(tmp_path, tmp_path, only_none)
    malformed = tmp_path / "bad.txt"
    malformed.write_text("a.png b.png\n")
    with pytest.raises(ValueError, match=r"bad\.txt:1"):
        KITTIDepth(tmp_path, tmp_path, malformed)
    with pytest.raises(FileNotFoundError, match="split_file"):
        KITTIDepth(tmp_path, tmp_path, tmp_path / "missing.txt")
    with pytest.raises(ValueError, match="mode"):
        KITTIDepth(tmp_path, tmp_path, empty, mode="test")
