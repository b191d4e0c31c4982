"""Every registered depth model forward and backward, the registry, LapDepth's parts."""

import builtins

import pytest
import torch

from depth import LapDepth, create_model, list_models
from depth.models.lapdepth import WSConv2d, laplacian_pyramid


@pytest.mark.parametrize("name", list_models())
def test_every_model_forward_backward(name):
    torch.manual_seed(0)
    model = create_model(name, max_depth=80.0)
    x = torch.rand(2, 3, 40, 56)
    depth = model(x)
    assert depth.shape == (2, 1, 40, 56)
    assert torch.isfinite(depth).all() and (depth > 0).all() and (depth < 80).all()
    depth.mean().backward()
    grads = [p.grad for p in model.parameters() if p.requires_grad]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)


def test_odd_sizes_and_eval(device):
    model = create_model("lapdepth_r18").to(device).eval()
    with torch.no_grad():
        assert model(torch.rand(1, 3, 37, 61, device=device)).shape == (1, 1, 37, 61)


def test_registry_lists_the_required_variants_and_rejects_unknown():
    assert {"lapdepth_r18", "lapdepth_r50", "lapdepth_rx101"} <= set(list_models())
    with pytest.raises(ValueError, match="lapdepth_r18"):
        create_model("lapdepth_vit")


def test_bad_input_shape():
    with pytest.raises(ValueError, match=r"\(B, 3, H, W\)"):
        create_model("lapdepth_r18")(torch.rand(1, 1, 32, 32))
    with pytest.raises(ValueError, match="norm"):
        LapDepth("resnet18", norm="ln")
    with pytest.raises(ValueError, match="arch"):
        LapDepth("vgg16")


def test_pretrained_without_timm_is_a_clear_error(monkeypatch):
    real_import = builtins.__import__

    def no_timm(name, *args, **kwargs):
        if name == "timm":
            raise ImportError("No module named 'timm'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_timm)
    with pytest.raises(ImportError, match="pip install timm"):
        create_model("lapdepth_r18", encoder_pretrained=True)


def test_weight_standardisation():
    conv = WSConv2d(3, 4, 3)
    x = torch.rand(1, 3, 5, 5)
    w = conv.weight
    standard = (w - w.mean(dim=(1, 2, 3), keepdim=True)) / (
        w.flatten(1).std(1).view(-1, 1, 1, 1) + 1e-5
    )
    expected = torch.nn.functional.conv2d(x, standard, conv.bias)
    torch.testing.assert_close(conv(x), expected)


def test_laplacian_pyramid_reconstructs_the_image():
    x = torch.rand(1, 3, 32, 48, dtype=torch.float64)
    bands = laplacian_pyramid(x, levels=3)
    assert [b.shape[-1] for b in bands] == [48, 24, 12]
    down = torch.nn.functional.interpolate(
        x, scale_factor=0.5, mode="bilinear", align_corners=False
    )
    up = torch.nn.functional.interpolate(down, scale_factor=2, mode="bilinear", align_corners=False)
    torch.testing.assert_close(bands[0] + up, x)


def test_imagenet_state_loads_every_key_or_fails_loudly():
    from depth.models.encoders import ResNetEncoder

    torch.manual_seed(0)
    source = ResNetEncoder("resnet18").state_dict()
    source |= {"layer4.0.conv1.weight": torch.zeros(1), "fc.weight": torch.zeros(1)}  # not ours
    encoder = ResNetEncoder("resnet18")
    encoder.load_imagenet_state(source)
    for name, value in encoder.state_dict().items():
        torch.testing.assert_close(value, source[name], msg=name)
    renamed = {k.replace("layer1.", "stage1."): v for k, v in source.items()}
    with pytest.raises(ValueError, match="missing"):
        ResNetEncoder("resnet18").load_imagenet_state(renamed)
    reshaped = source | {"conv1.weight": torch.zeros(64, 3, 3, 3)}
    with pytest.raises(ValueError, match=r"conv1\.weight"):
        ResNetEncoder("resnet18").load_imagenet_state(reshaped)
    with pytest.raises(ValueError, match="GroupNorm"):
        ResNetEncoder("resnet18", norm="gn").load_imagenet_state(source)


def test_lapdepth_refuses_an_integer_image_by_name():
    model = create_model("lapdepth_r18")
    with pytest.raises(TypeError, match=r"x: expected a float image in \[0, 1\], got torch.uint8"):
        model(torch.zeros(1, 3, 32, 64, dtype=torch.uint8))
