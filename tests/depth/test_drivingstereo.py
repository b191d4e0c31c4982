"""DrivingStereo's weather sets in their official layout: a fake tree, the loader, the ladder."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from depth.data import DrivingStereoWeather
from depth.robustness import main

NAME = "2018-08-17-09-45-58_2018-08-17-10-{:06d}"


def make_tree(root, weather="rainy", frames=2, size=(70, 100)):
    images = root / weather / "left-image-half-size"
    depths = root / weather / "depth-map-half-size"
    images.mkdir(parents=True)
    depths.mkdir(parents=True)
    rng = np.random.default_rng(0)
    for i in range(frames):
        Image.fromarray(rng.integers(0, 255, (*size, 3), dtype=np.uint8)).save(
            images / f"{NAME.format(i)}.jpg"
        )
        metres = np.where(rng.random(size) < 0.3, rng.uniform(3, 120, size), 0.0)
        Image.fromarray((metres * 256).astype(np.uint16)).save(depths / f"{NAME.format(i)}.png")
    return root


def test_the_loader_reads_the_official_layout_in_metres_cropped_to_32(tmp_path):
    root = make_tree(tmp_path / "ds")
    data = DrivingStereoWeather(root, "rainy")
    image, depth = data[0]
    assert len(data) == 2 and image.shape == (3, 64, 96) and depth.shape == (1, 64, 96)
    stored = np.asarray(Image.open(data.depths / f"{NAME.format(0)}.png"), np.float64) / 256
    crop = stored[6:, 2:98]  # the bottom 64 rows, the centred 96 columns
    expected = np.where(crop > 80, 0.0, crop)  # beyond 80 m: not scored
    assert np.allclose(depth[0].numpy(), expected, atol=1e-6)


def test_wrong_layouts_and_names_are_refused(tmp_path):
    with pytest.raises(ValueError, match="left-image-half-size"):
        DrivingStereoWeather(tmp_path, "rainy")
    with pytest.raises(ValueError, match="weather"):
        DrivingStereoWeather(tmp_path, "snowy")
    root = make_tree(tmp_path / "ds")
    (root / "rainy" / "depth-map-half-size" / f"{NAME.format(1)}.png").unlink()
    with pytest.raises(FileNotFoundError, match="depth map"):
        DrivingStereoWeather(root, "rainy")[1]


def test_the_ladder_scores_real_rain_without_the_dense_depth_corruptions(tmp_path, capsys):
    root = make_tree(tmp_path / "ds")
    argv = ["--drivingstereo", str(root), "--images", "2", "--out", str(tmp_path / "out")]
    assert main([*argv, "--quiet"]) == 0
    written = json.loads((tmp_path / "out" / "lapdepth_r18.json").read_text())
    assert written["settings"]["data"] == "drivingstereo:rainy"
    assert set(written["corruptions"]) == {"rcflane", "photoshop"}
    capsys.readouterr()
    loud = ["--drivingstereo", str(root), "--images", "2", "--out", str(tmp_path / "loud")]
    assert main(loud) == 0
    assert "lapdepth_r18" in capsys.readouterr().err  # the progress bar, on stderr
    assert main([*argv, "--kitti-raw", str(tmp_path)]) == 2
    assert "one data set at a time" in capsys.readouterr().err
