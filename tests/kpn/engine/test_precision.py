"""Mixed precision, channels-last and torch.compile in the trainers: close to float32 eager."""

import pytest
import torch

from depth.data import LaneScenes
from kpn.engine import JsonlLogger, Precision, load_checkpoint
from kpn.training.trainer import RestorerTrainConfig, train
from rainaug import RCFLaneAug


def first_losses(tmp_path, name, model="dlkpn_t", **options):
    config = RestorerTrainConfig.quick(
        model=model, crop=(32, 64), steps=2, batch=2, log_every=1, eval_every=2,
        ckpt_every=2, eval_size=2, workers=0, out=str(tmp_path / name), **options,
    )  # fmt: skip
    train(config, scene_factory=LaneScenes)
    return [r["loss"] for r in JsonlLogger(tmp_path / name / "log.jsonl").read() if "loss" in r]


def test_bf16_fp16_and_channels_last_train_close_to_float32(tmp_path):
    reference = first_losses(tmp_path, "fp32")
    for name, options, tolerance in (
        ("bf16", {"amp": "bf16"}, 0.05),
        ("fp16", {"amp": "fp16"}, 0.02),
        ("channels_last", {"channels_last": True}, 1e-4),
    ):
        losses = first_losses(tmp_path, name, **options)
        assert all(torch.isfinite(torch.tensor(losses))), name
        assert abs(losses[0] - reference[0]) <= tolerance * abs(reference[0]), name
    state = load_checkpoint(tmp_path / "fp16" / "checkpoints" / "ckpt_00000002.pt")
    assert state["scaler"]["scale"] > 0  # fp16's loss scale resumes with the run


def test_compiled_training_matches_eager_and_saves_plain_keys(tmp_path):
    reference = first_losses(tmp_path, "eager", model="kpn_t")  # kpn_t: the shortest compile
    losses = first_losses(tmp_path, "compiled", model="kpn_t", compile=True)
    torch.testing.assert_close(torch.tensor(losses), torch.tensor(reference), rtol=1e-3, atol=1e-5)
    state = load_checkpoint(tmp_path / "compiled" / "checkpoints" / "ckpt_00000002.pt")
    assert not any(k.startswith(("_orig_mod.", "module.")) for k in state["state_dict"])


def test_rain_stays_float32_under_autocast():
    images = torch.rand(2, 3, 32, 48)
    aug = RCFLaneAug.from_preset("heavy")
    params = aug.forward_parameters(images.shape)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        rained = aug(images, params=params)
    assert rained.dtype == torch.float32
    torch.testing.assert_close(rained, aug(images, params=params))


def test_bad_amp_mode_is_named():
    with pytest.raises(ValueError, match="amp"):
        Precision("fp8")


@pytest.mark.parametrize("native", [False, True])
def test_bf16_on_a_cpu_without_bf16_units_warns(monkeypatch, native):
    import warnings

    from kpn.engine import precision

    monkeypatch.setattr(precision, "cpu_has_bf16", lambda: native)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        Precision("bf16", "cpu")
        Precision("bf16", "cuda")  # a GPU's bf16 is never the CPU's question
        Precision("off", "cpu")
    messages = [str(w.message) for w in caught if "bf16 units" in str(w.message)]
    assert len(messages) == (0 if native else 1)
