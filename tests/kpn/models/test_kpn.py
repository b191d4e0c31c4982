"""Every registered restorer forward and backward; KPN/DLKPN behaviour and modes."""

import math

import pytest
import torch
import torch.nn.functional as F
from torch import nn

import kpn
from kpn import DLKPN, KPN, RainGate
from kpn.models.blocks import KernelUNet


@pytest.mark.parametrize("name", kpn.list_models())
def test_every_model_forward_backward(name):
    torch.manual_seed(0)
    model = kpn.create_model(name).train()
    x = torch.rand(2, 3, 30, 45)  # odd sizes: padded to 32 x 48 inside, cropped back
    out = model(x)
    assert out.shape == x.shape and torch.isfinite(out).all()
    out.mean().backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in model.parameters())


def test_registry():
    assert {"kpn_s", "kpn_efderain", "dlkpn_s", "dlkpn_base"} <= set(kpn.list_models())
    params = sum(p.numel() for p in kpn.create_model("kpn_efderain").parameters())
    assert 26e6 < params < 29e6  # EfDeRain's widths: about 27M parameters
    with pytest.raises(ValueError, match="dlkpn_s"):
        kpn.create_model("prenet_gru")


def test_starts_as_identity_and_clamps_in_eval(device):
    model = kpn.create_model("dlkpn_t").to(device).eval()
    x = torch.rand(2, 3, 24, 40, device=device)
    with torch.no_grad():
        out = model(x)
    assert (out - x).abs().max() < 0.02
    assert out.min() >= 0 and out.max() <= 1


def test_dlkpn_modes_and_stages():
    torch.manual_seed(0)
    model = DLKPN(widths=(8, 8, 16, 16, 16), light_widths=(8, 8, 8, 16, 16)).eval()
    x = torch.rand(3, 3, 32, 48)
    with torch.no_grad():
        stages = model(x, return_stages=True)
        assert stages["used_layer2"].all()
        model.mode = "single"
        single = model(x, return_stages=True)
        assert not single["used_layer2"].any()
        torch.testing.assert_close(single["of"], single["om"])
        torch.testing.assert_close(single["om"], stages["om"])
        model.mode, model.threshold = "adaptive", float(stages["severity"].median())
        adaptive = model(x, return_stages=True)
    chosen = adaptive["used_layer2"]
    assert chosen.tolist() == (stages["severity"] >= model.threshold).tolist()
    torch.testing.assert_close(
        adaptive["of"][chosen], stages["of"][chosen]
    )  # same layer 2 on the chosen
    torch.testing.assert_close(adaptive["of"][~chosen], stages["om"][~chosen])  # the rest skip it


def test_bad_inputs_and_settings():
    model = KPN(widths=(8, 8, 8, 8, 8))
    with pytest.raises(ValueError, match=r"\(B, 3, H, W\)"):
        model(torch.rand(1, 1, 16, 16))
    with pytest.raises(TypeError, match="float"):
        model(torch.ones(1, 3, 16, 16, dtype=torch.uint8))
    with pytest.raises(ValueError, match="kernel_size"):
        KPN(kernel_size=4)
    with pytest.raises(ValueError, match="mode"):
        DLKPN(mode="double")


def test_affine_layer_applies_gain_and_offset_after_the_kernels():
    """With identity kernels, a constant gain g and offset b give exactly g * x + b."""
    torch.manual_seed(0)
    model = KPN(widths=(8, 8, 8, 8, 8), affine=True, global_context=True).eval()
    smooth = model.layer.predictor.smooth_head
    with torch.no_grad():
        model.layer.predictor.head.weight.zero_()  # kernels: the centre tap, exactly
        smooth.weight.zero_()
        smooth.bias.copy_(torch.tensor([math.log(2.0), -0.3, -0.5, -0.7]))
        x = torch.rand(2, 3, 20, 36) * 0.5
        expected = 2 * x + torch.tensor([-0.3, -0.5, -0.7]).view(1, 3, 1, 1)
        torch.testing.assert_close(model(x), expected.clamp(0, 1), atol=1e-5, rtol=0)


def test_affine_layer_can_undo_fog_exactly():
    """Fog O_hat = t O + (1 - t) A is inverted by g = 1 / t, b = -A (1 - t) / t."""
    model = KPN(widths=(8, 8, 8, 8, 8), affine=True).eval()
    t, airlight = 0.4, 0.8
    with torch.no_grad():
        model.layer.predictor.head.weight.zero_()
        model.layer.predictor.smooth_head.weight.zero_()
        model.layer.predictor.smooth_head.bias.copy_(
            torch.tensor([-math.log(t)] + [-airlight * (1 - t) / t] * 3)
        )
        clean = torch.rand(1, 3, 16, 32)
        torch.testing.assert_close(model(t * clean + (1 - t) * airlight), clean, atol=1e-5, rtol=0)


def test_plain_kpn_is_efderain_exactly():
    plain = kpn.create_model("kpn_t")
    assert plain.layer.predictor.smooth_head is None and plain.layer.predictor.context is None
    assert not plain.layer.affine
    dlkpn = kpn.create_model("dlkpn_t")
    assert dlkpn.layer1.layer.affine and not dlkpn.layer2.affine


def test_head_at_half_resolution_equals_the_full_resolution_head():
    """The 1x1 head commutes with bilinear upsampling: running it first changes only rounding."""
    torch.manual_seed(0)
    unet = KernelUNet(3, (8, 16, 16, 32), out_channels=12).double()
    nn.init.normal_(unet.head.weight)
    nn.init.normal_(unet.head.bias)
    x = torch.rand(2, 3, 48, 80, dtype=torch.float64)
    features = [unet.encoder[0](x)]
    for block in unet.encoder[1:]:
        features.append(block(F.avg_pool2d(features[-1], 2)))
    y = features[-1]
    for block, skip in zip(unet.decoder, reversed(features[1:-1]), strict=True):
        y = block(torch.cat([skip, F.interpolate(y, size=skip.shape[-2:], mode="bilinear")], 1))
    reference = unet.head(F.interpolate(y, size=x.shape[-2:], mode="bilinear"))  # head last
    torch.testing.assert_close(unet(x), reference, rtol=1e-12, atol=1e-12)


def test_unet_maps_are_forwards_output_apart():
    unet = KernelUNet(3, (8, 16, 16, 32), out_channels=12, smooth_channels=4)
    nn.init.normal_(unet.smooth_head.weight)
    x = torch.rand(2, 3, 48, 80)
    kernels, smooth = unet.maps(x)
    assert kernels.shape == (2, 12, 48, 80) and smooth.shape == (2, 4, 48, 80)
    assert kernels.is_contiguous()  # no strided slice of a joined tensor reaches the filter
    torch.testing.assert_close(unet(x), torch.cat([kernels, smooth], 1), rtol=0, atol=0)
    plain = KernelUNet(3, (8, 16, 16, 32), out_channels=12)
    assert plain.maps(x)[1] is None and torch.equal(plain(x), plain.maps(x)[0])


@pytest.mark.parametrize("name", ["kpn_t", "dlkpn_t"])
def test_cpu_channels_last_convs_give_the_nchw_output(name, monkeypatch):
    """On the CPU the U-Nets and fusions run channels-last (faster); the output is unchanged."""
    torch.manual_seed(0)
    model = kpn.create_model(name).eval()
    for p in model.parameters():  # away from the identity start, so every conv matters
        p.data.add_(0.05 * torch.randn_like(p))
    x = torch.rand(2, 3, 48, 80)
    with torch.no_grad():
        fast = model(x)
        monkeypatch.setattr("kpn.models.blocks.channels_last_on_cpu", lambda t: t)
        reference = model(x)
        assert model(x.to(memory_format=torch.channels_last)).is_contiguous()
    assert fast.is_contiguous()
    torch.testing.assert_close(fast, reference, rtol=1e-5, atol=1e-5)
    assert not torch.equal(fast, x)


def test_unet_maps_are_contiguous_whatever_the_input_layout():
    unet = KernelUNet(3, (8, 16, 16, 32), out_channels=12, smooth_channels=4)
    kernels, smooth = unet.maps(torch.rand(1, 3, 32, 48).to(memory_format=torch.channels_last))
    assert kernels.is_contiguous() and smooth.is_contiguous()  # what the filter reads fastest


def test_dlkpn_layer2_refines_what_single_mode_returns():
    """In eval mode layer 2 gets layer 1's public (clamped) output, not its raw overshoot."""
    torch.manual_seed(0)
    model = DLKPN(widths=(8, 8, 16, 16, 16), light_widths=(8, 8, 8, 16, 16)).eval()
    with torch.no_grad():
        model.layer1.layer.predictor.smooth_head.bias[1:] = 0.3  # offset: bright pixels pass 1
        x = torch.rand(2, 3, 32, 48)
        single = model(x, mode="single")
        assert (model.layer1.layer(x, x) > 1).any()  # the raw layer-1 output overshoots
        expected = model.layer2(torch.cat([x, single], dim=1), single).clamp(0, 1)
        torch.testing.assert_close(model(x, mode="full"), expected)


def _gated_twin(seed=0):
    """A small DLKPN and the same weights with a rain gate."""
    torch.manual_seed(seed)
    small = dict(widths=(8, 8, 16, 16, 16), light_widths=(8, 8, 8, 16, 16))
    plain, gated = DLKPN(**small).eval(), DLKPN(**small, gate=True).eval()
    missing, unexpected = gated.load_state_dict(plain.state_dict(), strict=False)
    assert not unexpected and missing and all(k.startswith("gate.") for k in missing)
    return plain, gated


def test_rain_gate_blends_input_and_restoration_by_its_probability():
    plain, gated = _gated_twin()
    x = torch.rand(3, 3, 30, 45)
    with torch.no_grad():
        stages = gated(x, return_stages=True)
        restored = plain(x, return_stages=True)
    p = torch.sigmoid(stages["gate_logit"])
    assert stages["gate_logit"].shape == (3,)
    torch.testing.assert_close(stages["severity"], p)
    torch.testing.assert_close(stages["om"], restored["om"])  # layer 1 before the blend
    expected = x + p.view(-1, 1, 1, 1) * (restored["of"] - x)  # the formula written out
    torch.testing.assert_close(stages["of"], expected)
    for logit, target in ((-100.0, x), (100.0, restored["of"])):  # sure clean, sure rained
        nn.init.zeros_(gated.gate.head.weight)
        nn.init.constant_(gated.gate.head.bias, logit)
        with torch.no_grad():
            torch.testing.assert_close(gated(x), target)


def test_a_given_gate_logit_replaces_the_gates_own_decision():
    plain, gated = _gated_twin()
    x, logit = torch.rand(2, 3, 30, 45), torch.tensor([-1.0, 2.0])
    with torch.no_grad():
        stages = gated(x, return_stages=True, gate_logit=logit)
        expected = torch.lerp(x, plain(x), torch.sigmoid(logit).view(-1, 1, 1, 1))
    torch.testing.assert_close(stages["of"], expected)
    torch.testing.assert_close(stages["gate_logit"], logit)
    with pytest.raises(ValueError, match="without a rain gate"):
        plain(x, gate_logit=logit)
    with pytest.raises(ValueError, match=r"expected shape \(2,\)"):
        gated(x, gate_logit=torch.zeros(1))


def test_rain_gate_starts_open_and_learns_from_the_restoration_loss():
    _, gated = _gated_twin()
    assert gated.gate.head.bias.item() == 3.0  # sigmoid(3) ~ 0.95: the restoration passes
    gated.train()
    gated(torch.rand(2, 3, 32, 48)).mean().backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in gated.gate.parameters())


@pytest.mark.parametrize("pool", ["mean", "max"])
def test_rain_gate_pools_its_features_over_the_image(pool):
    torch.manual_seed(0)
    gate = RainGate(pool=pool)
    x = torch.rand(2, 3, 40, 64)
    features = gate.features(x)  # (2, 64, 2, 2): five 2x downsamplings
    pooled = features.flatten(2).mean(2) if pool == "mean" else features.flatten(2).max(2).values
    expected = pooled @ gate.head.weight[0] + gate.head.bias
    torch.testing.assert_close(gate(x), expected)
    assert DLKPN(gate=True, gate_pool=pool).gate.pool == pool


def test_rain_gate_pooling_is_checked():
    with pytest.raises(ValueError, match="pool must be one of"):
        RainGate(pool="median")
    for gate in (True, False):
        with pytest.raises(ValueError, match="gate_pool must be one of"):
            DLKPN(gate=gate, gate_pool="median")


def test_gated_adaptive_mode_skips_layer2_where_the_gate_says_clean():
    plain, gated = _gated_twin(seed=1)
    x = torch.rand(4, 3, 32, 48)
    with torch.no_grad():
        full = gated(x, return_stages=True)
        gated.mode, gated.threshold = "adaptive", float(full["severity"].median())
        adaptive = gated(x, return_stages=True)
        single = plain(x, mode="single")
    chosen = adaptive["used_layer2"]
    assert chosen.tolist() == (full["severity"] >= gated.threshold).tolist()
    assert 0 < int(chosen.sum()) < 4
    torch.testing.assert_close(adaptive["of"][chosen], full["of"][chosen])
    p = full["severity"][~chosen].view(-1, 1, 1, 1)
    expected = x[~chosen] + p * (single[~chosen] - x[~chosen])  # layer 1 only, blended
    torch.testing.assert_close(adaptive["of"][~chosen], expected)
