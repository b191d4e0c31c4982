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


def _restorer_checkpoint(tmp_path):
    from kpn import create_model
    from kpn.engine import model_state, save_checkpoint

    torch.manual_seed(0)
    return save_checkpoint(tmp_path / "restorer", model_state(create_model("kpn_t")) | {"step": 0})


def test_finetune_restorer_trains_both_and_resumes_exactly(tmp_path):
    restorer = str(_restorer_checkpoint(tmp_path))
    config = dict(steps=4, ckpt_every=2, eval_every=100, keep=5, restorer=restorer)
    config |= dict(finetune_restorer=True, restorer_lr=1e-3)
    train(tiny(tmp_path / "full", **config))
    start = load_checkpoint(restorer)["state_dict"]
    end = load_checkpoint(tmp_path / "full" / "checkpoints" / "ckpt_00000004.pt")
    assert end["restorer"] == restorer and end["config"]["restorer_lr"] == 1e-3
    moved = [not torch.equal(start[k], v) for k, v in end["restorer_state"]["state_dict"].items()]
    assert any(moved)  # the restorer learned; a frozen one would not move
    resumed = tmp_path / "resumed"
    (resumed / "checkpoints").mkdir(parents=True)
    shutil.copy(tmp_path / "full" / "checkpoints" / "ckpt_00000002.pt", resumed / "checkpoints")
    train(tiny(resumed, **config, resume="auto"))
    again = load_checkpoint(resumed / "checkpoints" / "ckpt_00000004.pt")
    for part in ("state_dict",):
        for name, value in end[part].items():
            torch.testing.assert_close(again[part][name], value, rtol=0, atol=0, msg=name)
    for name, value in end["restorer_state"]["state_dict"].items():
        torch.testing.assert_close(
            again["restorer_state"]["state_dict"][name], value, rtol=0, atol=0, msg=name
        )


def test_pipeline_from_a_finetuned_checkpoint_carries_its_restorer(tmp_path):
    from depth.framework import KPNDepth

    restorer = str(_restorer_checkpoint(tmp_path))
    config = dict(steps=2, ckpt_every=2, eval_every=100, restorer=restorer)
    train(tiny(tmp_path, **config, finetune_restorer=True, restorer_lr=1e-3))
    pipeline = KPNDepth.from_checkpoints(tmp_path / "checkpoints" / "ckpt_00000002.pt")
    saved = load_checkpoint(tmp_path / "checkpoints" / "ckpt_00000002.pt")["restorer_state"]
    for name, value in pipeline.restorer.state_dict().items():
        torch.testing.assert_close(value, saved["state_dict"][name])


def test_frozen_restorer_does_not_move_and_is_not_saved(tmp_path):
    restorer = str(_restorer_checkpoint(tmp_path))
    train(tiny(tmp_path, steps=2, ckpt_every=2, eval_every=100, restorer=restorer))
    state = load_checkpoint(tmp_path / "checkpoints" / "ckpt_00000002.pt")
    assert "restorer_state" not in state and state["restorer"] == restorer
    from depth.framework import KPNDepth

    pipeline = KPNDepth.from_checkpoints(tmp_path / "checkpoints" / "ckpt_00000002.pt")
    behind = load_checkpoint(restorer)["state_dict"]  # the one it was trained behind
    for name, value in pipeline.restorer.state_dict().items():
        torch.testing.assert_close(value, behind[name], msg=name)


def test_finetune_without_a_restorer_is_refused(tmp_path):
    with pytest.raises(ValueError, match="finetune_restorer"):
        train(tiny(tmp_path, steps=1, finetune_restorer=True))


def test_depth_fog_rains_with_the_scene_depth(tmp_path, monkeypatch):
    calls = []
    from rainaug import RCFLaneAug

    original = RCFLaneAug.forward

    def spy(self, *args, **kwargs):
        calls.append(kwargs.get("depth"))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(RCFLaneAug, "forward", spy)
    train(tiny(tmp_path, steps=2, eval_every=100, ckpt_every=100, depth_fog=True))
    assert len(calls) == 2 and all(d is not None and d.shape[1] == 1 for d in calls)


def test_init_starts_from_a_depth_checkpoint(tmp_path):
    train(tiny(tmp_path / "a", steps=2, ckpt_every=2, eval_every=100))
    init = str(tmp_path / "a" / "checkpoints" / "ckpt_00000002.pt")
    model = trainer.build_model(tiny(tmp_path / "b", init=init), torch.device("cpu"))
    saved = load_checkpoint(init)["state_dict"]  # once: each load verifies its checksums
    for name, value in model.depth_model.state_dict().items():
        torch.testing.assert_close(value, saved[name], msg=name)
    with pytest.raises(ValueError, match="init"):
        trainer.build_model(tiny(tmp_path / "c", init=init, model="lapdepth_r34"), "cpu")


def test_adversarial_rcflane_and_physical_runs_train_and_keep_batch_norm_in_train_mode(tmp_path):
    from depth.train import DepthTask

    seen = []
    original = DepthTask.adversarial_rainy

    def spy(self, clean, depth):
        rainy = original(self, clean, depth)
        seen.append(self.model.training)  # back in train mode after the ascent
        return rainy

    DepthTask.adversarial_rainy = spy
    try:
        train(tiny(tmp_path / "adv", steps=2, eval_every=2, ckpt_every=2, adversarial_rain=1))
        metrics = train(tiny(tmp_path / "phys", steps=2, eval_every=2, ckpt_every=2,
                             rain="physical:25", adversarial_rain=1))  # fmt: skip
    finally:
        DepthTask.adversarial_rainy = original
    assert seen == [True, True, True, True]
    assert metrics["n_images"] == 2


@pytest.mark.parametrize(
    ("settings", "flag"),
    [
        ({"adversarial_rain": 2, "rain": "none"}, "adversarial_rain"),
        ({"adversarial_mix": 0.25}, "adversarial_mix"),
        ({"depth_fog": True, "rain": "physical:25"}, "depth_fog"),
    ],
)
def test_flags_that_would_be_ignored_are_refused_by_name(settings, flag):
    with pytest.raises(ValueError, match=f"^{flag} "):
        DepthTrainConfig(**settings)


def test_lens_and_night_rain_train_from_a_fixed_held_out_draw():
    clean, depth = torch.rand(2, 3, 48, 160), torch.full((2, 1, 48, 160), 20.0)
    config = DepthTrainConfig(rain="physical-night:25")
    first = trainer.held_out_rainy(config, clean, depth)
    assert torch.equal(first, trainer.held_out_rainy(config, clean, depth))  # one fixed draw
    assert first.mean() < 0.5 * clean.mean()
    state = torch.random.get_rng_state()
    trainer.held_out_rainy(DepthTrainConfig(rain="physical-lens:25"), clean, depth)
    assert torch.equal(state, torch.random.get_rng_state())  # the caller's RNG untouched
    with pytest.raises(ValueError, match=r"adversarial_rain .*not the lens and light"):
        DepthTrainConfig(rain="physical-lens:25", adversarial_rain=1)
