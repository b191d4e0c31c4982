"""Every registered restorer forward and backward; KPN/DLKPN behaviour and modes."""

import pytest
import torch

import kpn
from kpn import DLKPN, KPN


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
        kpn.create_model("prenet")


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
