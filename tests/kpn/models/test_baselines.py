"""The Table 1 baselines: PReNet family (official layout) and DRSformer."""

import pytest
import torch
import torch.nn.functional as F

import kpn
from kpn.engine import CheckpointError
from kpn.models.drsformer import TOP_K_RATIOS, TopKSparseAttention
from kpn.models.prenet import PReNet, from_official
from kpn.training.trainer import RestorerTrainConfig, train


@pytest.mark.parametrize(
    ("name", "params"),
    [("prenet", 168_963), ("prn", 95_107), ("prenet_r", 94_979), ("prn_r", 21_123)],
)
def test_prenet_family_has_the_official_parameter_counts(name, params):
    assert sum(p.numel() for p in kpn.create_model(name).parameters()) == params


def test_drsformer_has_the_papers_size():
    params = sum(p.numel() for p in kpn.create_model("drsformer").parameters())
    assert abs(params - 33.66e6) <= 0.01 * 33.66e6
    assert sum(p.numel() for p in kpn.create_model("drsformer_t").parameters()) < 2e6


def official_state(recurrent: bool, shared: bool) -> dict[str, torch.Tensor]:
    """A checkpoint laid out as the authors' networks.py saves it (DataParallel prefix)."""
    g = torch.Generator().manual_seed(0)
    shapes = {"conv0.0": (32, 6)}
    shapes |= {f"res_conv{k}.{j}": (32, 32) for k in range(1, 2 if shared else 6) for j in (0, 2)}
    if recurrent:
        shapes |= {f"conv_{gate}.0": (32, 64) for gate in "ifgo"}
    shapes["conv.0"] = (3, 32)
    state = {}
    for name, (out, inp) in shapes.items():
        state[f"module.{name}.weight"] = torch.randn(out, inp, 3, 3, generator=g) * 0.05
        state[f"module.{name}.bias"] = torch.randn(out, generator=g) * 0.05
    return state


def official_forward(state: dict, x: torch.Tensor, recurrent: bool, shared: bool) -> torch.Tensor:
    """The official forward pass, written out with F.conv2d on the official keys."""
    w = {k.removeprefix("module."): v for k, v in state.items()}

    def conv(name, t):
        return F.conv2d(t, w[f"{name}.weight"], w[f"{name}.bias"], padding=1)

    out = x
    h = c = torch.zeros(x.shape[0], 32, *x.shape[-2:])
    for _ in range(6):
        feat = F.relu(conv("conv0.0", torch.cat((x, out), 1)))
        if recurrent:
            joint = torch.cat((feat, h), 1)
            i, f = torch.sigmoid(conv("conv_i.0", joint)), torch.sigmoid(conv("conv_f.0", joint))
            g, o = torch.tanh(conv("conv_g.0", joint)), torch.sigmoid(conv("conv_o.0", joint))
            c = f * c + i * g
            h = o * torch.tanh(c)
            feat = h
        for k in range(5):
            block = f"res_conv{1 if shared else k + 1}"
            feat = F.relu(F.relu(conv(f"{block}.2", F.relu(conv(f"{block}.0", feat)))) + feat)
        out = conv("conv.0", feat) + x
    return out


@pytest.mark.parametrize(
    ("name", "recurrent", "shared"),
    [
        ("prenet", True, False),
        ("prn", False, False),
        ("prenet_r", True, True),
        ("prn_r", False, True),
    ],
)
def test_official_weights_load_and_give_the_official_output(name, recurrent, shared):
    state = official_state(recurrent, shared)
    model = from_official(kpn.create_model(name), state).train()
    x = torch.rand(2, 3, 17, 23)
    with torch.no_grad():
        torch.testing.assert_close(model(x), official_forward(state, x, recurrent, shared))
    # the parameters come in the official order, with the official shapes
    official = [v.shape for v in state.values()]
    assert [p.shape for p in model.parameters()] == official


def test_official_checkpoint_of_another_variant_is_refused():
    with pytest.raises(CheckpointError, match=r"PReNet checkpoint \(missing \[.conv_f"):
        from_official(kpn.create_model("prenet"), official_state(False, False))
    with pytest.raises(CheckpointError, match="unexpected"):
        from_official(kpn.create_model("prn_r"), official_state(False, False))
    bad = official_state(False, True)
    bad["module.conv.0.weight"] = torch.zeros(3, 32, 5, 5)
    with pytest.raises(CheckpointError, match="shape"):
        from_official(kpn.create_model("prn_r"), bad)


def test_prenet_stages_and_eval_clamp():
    model = PReNet(stages=3).eval()
    stages = model(torch.rand(1, 3, 9, 11) * 1.5, return_stages=True)  # overshoot: clamped
    assert len(stages) == 3 and all(0 <= s.min() and s.max() <= 1 for s in stages)
    with pytest.raises(ValueError, match="x: expected"):
        model(torch.rand(1, 4, 9, 11))


@pytest.mark.parametrize("name", ["prenet", "prn_r"])
def test_prenet_cpu_channels_last_gives_the_nchw_output(name, monkeypatch):
    """On the CPU the stages' convs run channels-last (faster); the output is unchanged."""
    torch.manual_seed(0)
    model, x = kpn.create_model(name).eval(), torch.rand(2, 3, 24, 40)
    with torch.no_grad():
        fast = model(x)
        monkeypatch.setattr("kpn.models.prenet.channels_last_on_cpu", lambda t: t)
        reference = model(x)
    assert fast.is_contiguous()
    torch.testing.assert_close(fast, reference, rtol=1e-5, atol=1e-5)


def test_top_k_attention_matches_four_separate_masks():
    torch.manual_seed(0)
    attention = TopKSparseAttention(dim=12, heads=2)
    with torch.no_grad():
        attention.mix.copy_(torch.tensor([0.1, 0.2, 0.3, 0.4]))
    x = torch.randn(2, 12, 5, 7)
    # reference: the four top-k masks built one by one, as the paper describes
    q, k, v = attention.qkv_dw(attention.qkv(x)).reshape(2, 3, 2, 6, 35).unbind(1)
    scores = F.normalize(q, dim=-1) @ F.normalize(k, dim=-1).transpose(-2, -1)
    scores = scores * attention.temperature
    out = 0
    for weight, ratio in zip(attention.mix, TOP_K_RATIOS, strict=True):
        top = scores.topk(int(6 * ratio), dim=-1).indices
        mask = torch.zeros_like(scores).scatter(-1, top, 1.0)
        probs = torch.where(mask > 0, scores, torch.full_like(scores, float("-inf"))).softmax(-1)
        out = out + weight * (probs @ v)
    expected = attention.project_out(out.reshape(2, 12, 5, 7))
    torch.testing.assert_close(attention(x), expected)


def test_drsformer_any_size_and_clamped_in_eval():
    model = kpn.create_model("drsformer_t").eval()
    x = torch.rand(1, 3, 21, 35)
    with torch.no_grad():
        out = model(x)
    assert out.shape == x.shape and 0 <= out.min() and out.max() <= 1
    with pytest.raises(ValueError, match="heads"):
        kpn.create_model("drsformer_t", heads=(1, 1, 3, 2))


@pytest.mark.parametrize(("name", "sign"), [("prn_r", -1), ("drsformer_t", 1)])
def test_trainer_uses_the_models_own_recipe(tmp_path, name, sign):
    recipe = kpn.recipe(name)
    config = RestorerTrainConfig.quick(
        model=name, crop=(32, 48), steps=2, batch=2, eval_every=2, ckpt_every=2, log_every=1,
        eval_size=2, workers=0, out=str(tmp_path),
    )  # fmt: skip
    from depth.data import LaneScenes

    train(config, scene_factory=LaneScenes)
    from kpn.engine import JsonlLogger, load_checkpoint

    records = [r for r in JsonlLogger(tmp_path / "log.jsonl").read() if "loss" in r]
    assert all(sign * r["loss"] > 0 for r in records)  # PReNet's loss is -SSIM, DRSformer's L1
    assert records[0]["lr"] <= recipe.lr
    groups = load_checkpoint(tmp_path / "checkpoints" / "ckpt_00000002.pt")["optimizer"]
    assert groups["param_groups"][0].get("weight_decay", 0) == recipe.options.get("weight_decay", 0)
