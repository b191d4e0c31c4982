"""``kpn derain``: folders in, folders out, resumable, bad input named."""

import json
from pathlib import Path

import cv2
import numpy as np
import torch
from kornia.io import ImageLoadType, load_image, write_image

from depth.data import LaneScenes
from kpn.cli import main
from kpn.engine import model_state, save_checkpoint
from rainaug import RCFLaneAug


def image(channels: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(channels, 20, 30, generator=g) * 255).to(torch.uint8)


def make_src(root):
    (root / "day" / "a").mkdir(parents=True)
    write_image(str(root / "day" / "a" / "rgb.png"), image(3, 0))
    write_image(str(root / "day" / "gray.png"), image(1, 1))
    write_image(str(root / "rgba.png"), image(4, 2))
    write_image(str(root / "photo.jpg"), image(3, 3))
    (root / "broken.png").write_bytes(b"not an image")
    sixteen = (np.random.default_rng(0).random((8, 8, 3)) * 65535).astype(np.uint16)
    cv2.imwrite(str(root / "sixteen_bit.png"), sixteen)  # refused, not misread as 8-bit
    (root / "notes.txt").write_text("ignored")
    return root


def run(*args) -> int:
    return main(["derain", *map(str, args), "--quiet", "--device", "cpu"])


def test_derain_a_folder_resumably(tmp_path, capsys):
    src, dst = make_src(tmp_path / "src"), tmp_path / "dst"
    assert run(src, dst, "--model", "kpn_t") == 1  # unreadable files: broken.png, sixteen_bit.png
    err = capsys.readouterr().err
    assert "broken.png" in err and "sixteen_bit.png: " in err and "8-bit" in err
    for relative in ("day/a/rgb.png", "day/gray.png", "rgba.png", "photo.jpg"):
        assert (dst / relative).is_file(), relative
    records = [json.loads(line) for line in (dst / "manifest.jsonl").read_text().splitlines()]
    conversions = {r["file"].split("dst/")[1]: r["conversions"] for r in records}
    assert conversions["day/gray.png"] == ["gray -> RGB"]
    assert conversions["rgba.png"] == ["RGBA -> RGB (alpha dropped)"]
    assert all(r["height"] == 20 and r["width"] == 30 for r in records)
    assert not list(dst.rglob(".*tmp*"))  # atomic writes leave no temporaries
    assert run(src, dst, "--model", "kpn_t") == 1  # a rerun skips what is done
    assert len((dst / "manifest.jsonl").read_text().splitlines()) == len(records)


def test_adaptive_mode_records_whether_layer2_ran(tmp_path):
    import kpn

    model = kpn.create_model("dlkpn_t", pretrained=True)
    # A scene at least 320 px wide: the gate was fitted on 160x512 crops, and on much smaller
    # images (96x160) it takes some clean scenes for rain (README, "rain gate").
    clean = LaneScenes(1, (96, 320), 1000).batch([0])[0][0]  # a scene: layer 2 skipped
    torch.manual_seed(0)
    rainy = RCFLaneAug.from_preset("heavy")(clean[None])[0]  # heavy rain: layer 2 runs
    src = tmp_path / "src"
    src.mkdir()
    for name, picture in (("clean.png", clean), ("rainy.png", rainy)):
        write_image(str(src / name), (picture * 255).round().to(torch.uint8))
    assert run(src, tmp_path / "dst", "--model", "dlkpn_t", "--mode", "adaptive") == 0
    records = [
        json.loads(x) for x in (tmp_path / "dst" / "manifest.jsonl").read_text().split("\n") if x
    ]
    for record in records:  # the same decision as the model's own on the written input
        source = src / Path(record["file"]).name
        x = load_image(str(source), ImageLoadType.RGB32)[None]
        with torch.no_grad():
            used = model(x, mode="adaptive", return_stages=True)["used_layer2"]
        assert record["layer2"] is bool(used.any())
    assert sorted(r["layer2"] for r in records) == [False, True]
    assert run(src, tmp_path / "tiled", "--model", "dlkpn_t", "--mode", "adaptive", "--tile",
               "16", "--overlap", "4") == 0  # fmt: skip


def test_bad_arguments_are_named(tmp_path, capsys):
    src = make_src(tmp_path / "src")
    assert run(src, src / "out", "--model", "kpn_t") == 2
    assert "DST" in capsys.readouterr().err
    assert run(src, tmp_path / "d1", "--model", "kpn_t", "--mode", "adaptive") == 2
    assert "--mode" in capsys.readouterr().err
    assert run(src, tmp_path / "d2", "--model", "kpn_t", "--tile", "32", "--overlap", "32") == 2
    assert "twice the overlap" in capsys.readouterr().err
    depth_ckpt = save_checkpoint(
        tmp_path / "ck", model_state(torch.nn.Conv2d(3, 1, 1)) | {"step": 1}
    )
    assert run(src, tmp_path / "d3", "--checkpoint", depth_ckpt) == 2
    assert "not a kpn model" in capsys.readouterr().err
    assert run(tmp_path / "missing", tmp_path / "d4") == 2
