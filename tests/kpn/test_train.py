"""The restorer trainer: held-out PSNR rises above the rainy input's; gating; resume; data."""

import pytest
import torch
from kornia.io import write_image

import kpn
from depth.data import LaneScenes
from kpn.engine import JsonlLogger, load_checkpoint
from kpn.train import RestorerTrainConfig, train
from rainaug import RCFLaneAug


def tiny(tmp_path, **overrides):
    base = dict(
        model="dlkpn_t",
        crop=(32, 96),
        steps=150,
        batch=4,
        lr=1e-3,
        eval_every=150,
        eval_size=4,
        ckpt_every=150,
        log_every=10,
        out=str(tmp_path),
        device="cpu",
        rain="rainkitti",
        clean_fraction=0.25,
    )
    return RestorerTrainConfig(**(base | overrides))


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("restorer")
    metrics = train(tiny(out), scene_factory=LaneScenes)
    return out, metrics


def test_held_out_psnr_rises_above_the_rainy_input(trained):
    out, metrics = trained
    assert metrics["psnr_of"] > metrics["psnr_rainy"] + 1.0
    assert metrics["psnr_om"] > metrics["psnr_rainy"]
    records = JsonlLogger(out / "log.jsonl").read()
    assert [r["step"] for r in records if "loss" in r] == list(range(10, 151, 10))
    assert any("eval_psnr_of" in r for r in records)
    assert (out / "restored_step000150.png").is_file()


def test_adaptive_gating_separates_clean_from_heavy_rain(trained):
    out, _ = trained
    state = load_checkpoint(out / "checkpoints" / "ckpt_00000150.pt")
    model = kpn.create_model(state["model"])
    model.load_state_dict(state["state_dict"])
    model.eval()
    clean = LaneScenes(8, (32, 96), seed=77).batch(range(8))[0]
    torch.manual_seed(0)
    heavy = RCFLaneAug.from_preset("heavy")(clean)
    with torch.no_grad():
        severity_clean = model(clean, return_stages=True)["severity"]
        severity_heavy = model(heavy, return_stages=True)["severity"]
    assert severity_heavy.min() > severity_clean.max()
    model.mode, model.threshold = (
        "adaptive",
        float((severity_heavy.min() + severity_clean.max()) / 2),
    )
    with torch.no_grad():
        used = model(torch.cat([clean[:4], heavy[:4]]), return_stages=True)["used_layer2"]
    assert used.tolist() == [False] * 4 + [True] * 4


def test_resume_reproduces_the_uninterrupted_run(tmp_path):
    import shutil

    full, resumed = tmp_path / "full", tmp_path / "resumed"
    train(tiny(full, steps=4, ckpt_every=2, eval_every=100, keep=5), scene_factory=LaneScenes)
    (resumed / "checkpoints").mkdir(parents=True)
    shutil.copy(full / "checkpoints" / "ckpt_00000002.pt", resumed / "checkpoints")
    train(
        tiny(resumed, steps=4, ckpt_every=2, eval_every=100, resume="auto"),
        scene_factory=LaneScenes,
    )
    a = load_checkpoint(full / "checkpoints" / "ckpt_00000004.pt")["state_dict"]
    b = load_checkpoint(resumed / "checkpoints" / "ckpt_00000004.pt")["state_dict"]
    for name in a:
        torch.testing.assert_close(a[name], b[name], rtol=0, atol=0, msg=name)


def test_folder_data_and_stage_targets(tmp_path):
    folder = tmp_path / "images"
    folder.mkdir()
    images, _ = LaneScenes(3, (48, 120)).batch(range(3))
    for i, image in enumerate(images):
        write_image(folder / f"{i}.png", (image * 255).round().to(torch.uint8))
    config = tiny(
        tmp_path / "run",
        data=f"folder:{folder}",
        steps=3,
        batch=2,
        eval_size=2,
        workers=0,
        stage_targets=True,
        model="kpn_t",
    )
    metrics = train(config)
    assert {"psnr_rainy", "psnr_of", "ssim_of"} <= set(metrics)


def test_bad_data_sources(tmp_path):
    with pytest.raises(ValueError, match="scene factory"):
        train(tiny(tmp_path, steps=1))
    with pytest.raises(ValueError, match="folder:PATH"):
        train(tiny(tmp_path, steps=1, data="kitti"), scene_factory=LaneScenes)
    with pytest.raises(ValueError, match="no PNG/JPEG"):
        train(tiny(tmp_path, steps=1, data=f"folder:{tmp_path}"))
