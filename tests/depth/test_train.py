"""The depth trainer: learns, resumes exactly, refuses a non-finite loss."""

import shutil

import pytest
import torch

import depth.train as trainer
from depth.train import DepthTrainConfig, train
from kpn.engine import JsonlLogger, load_checkpoint


def tiny(tmp_path, **overrides):
    base = dict(
        size=(64, 160),
        steps=30,
        batch=2,
        lr=3e-4,
        eval_every=30,
        eval_size=2,
        ckpt_every=30,
        log_every=1,
        out=str(tmp_path),
        device="cpu",
        rain="light",
    )
    return DepthTrainConfig(**(base | overrides))


def test_short_run_learns_and_writes_everything(tmp_path):
    metrics = train(tiny(tmp_path))
    losses = [r["loss"] for r in JsonlLogger(tmp_path / "log.jsonl").read() if "loss" in r]
    assert len(losses) == 30
    assert sum(losses[-5:]) / 5 < 0.85 * sum(losses[:5]) / 5
    assert all(0 <= metrics[k] for k in ("abs_rel", "rmse", "a1")) and metrics["n_images"] == 2
    assert (tmp_path / "checkpoints" / "ckpt_00000030.pt").is_file()
    assert (tmp_path / "depth_step000030.png").is_file()
    state = load_checkpoint(tmp_path / "checkpoints" / "ckpt_00000030.pt")
    assert (
        state["model"] == "lapdepth_r18"
        and state["step"] == 30
        and state["config"]["rain"] == "light"
    )


def test_resume_reproduces_the_uninterrupted_run(tmp_path):
    full = tmp_path / "full"
    train(tiny(full, steps=6, ckpt_every=3, eval_every=100, keep=5))
    resumed = tmp_path / "resumed"
    (resumed / "checkpoints").mkdir(parents=True)
    shutil.copy(full / "checkpoints" / "ckpt_00000003.pt", resumed / "checkpoints")
    train(tiny(resumed, steps=6, ckpt_every=3, eval_every=100, keep=5, resume="auto"))
    a = load_checkpoint(full / "checkpoints" / "ckpt_00000006.pt")["state_dict"]
    b = load_checkpoint(resumed / "checkpoints" / "ckpt_00000006.pt")["state_dict"]
    assert a.keys() == b.keys()
    for name in a:
        torch.testing.assert_close(a[name], b[name], rtol=0, atol=0, msg=name)


def test_resume_refuses_another_model(tmp_path):
    train(tiny(tmp_path, steps=1, ckpt_every=1, eval_every=100))
    with pytest.raises(ValueError, match="lapdepth_r18"):
        train(tiny(tmp_path, steps=2, model="lapdepth_r34", resume="auto"))


def test_non_finite_loss_stops_with_the_step(tmp_path, monkeypatch):
    monkeypatch.setattr(trainer, "silog_loss", lambda pred, gt: pred.mean() * float("nan"))
    with pytest.raises(FloatingPointError, match="step 0"):
        train(tiny(tmp_path, steps=2))
    assert not (tmp_path / "checkpoints").exists()  # nothing corrupted was saved


def test_skip_nonfinite_counts_and_keeps_weights(tmp_path, monkeypatch):
    monkeypatch.setattr(trainer, "silog_loss", lambda pred, gt: pred.mean() * float("nan"))
    train(tiny(tmp_path, steps=3, ckpt_every=3, eval_every=100, skip_nonfinite=True))
    records = JsonlLogger(tmp_path / "log.jsonl").read()
    assert [r["skipped"] for r in records if "skipped" in r] == [1, 2, 3]
    state = load_checkpoint(tmp_path / "checkpoints" / "ckpt_00000003.pt")
    assert all(
        torch.isfinite(v).all() for v in state["state_dict"].values() if v.is_floating_point()
    )
