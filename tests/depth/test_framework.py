"""KPNDepth: baseline, frozen restorer, checkpoints."""

import pytest
import torch
from torch import nn

import kpn
from depth import KPNDepth, create_model
from kpn.engine import CheckpointError, model_state, save_checkpoint


class Brighten(nn.Module):
    """A tiny image-to-image restorer for tests."""

    def __init__(self, channels: int = 3) -> None:
        super().__init__()
        self.conv = nn.Conv2d(channels, channels, 3, padding=1)
        self.norm = nn.BatchNorm2d(channels)

    def forward(self, x):
        return torch.sigmoid(self.norm(self.conv(x)))


@pytest.fixture
def registered():
    """``test_brighten`` in kpn's registry for the test, removed afterwards."""
    kpn.MODELS.register("test_brighten")(Brighten)
    yield
    kpn.MODELS.unregister("test_brighten")


def test_baseline_is_the_depth_model():
    torch.manual_seed(0)
    depth_model = create_model("lapdepth_r18").eval()
    x = torch.rand(1, 3, 32, 48)
    torch.testing.assert_close(KPNDepth(depth_model)(x), depth_model(x))


def test_frozen_restorer_stays_in_eval_without_gradients(registered):
    restorer = kpn.create_model("test_brighten")
    model = KPNDepth(create_model("lapdepth_r18"), restorer).train()
    assert model.depth_model.training and not restorer.training
    assert not any(p.requires_grad for p in restorer.parameters())
    running = restorer.norm.running_mean.clone()
    model(torch.rand(2, 3, 32, 48)).mean().backward()
    assert all(p.grad is None for p in restorer.parameters())
    torch.testing.assert_close(
        restorer.norm.running_mean, running
    )  # eval mode: statistics untouched
    x = torch.rand(1, 3, 32, 48)
    torch.testing.assert_close(model.eval()(x), model.depth_model(restorer(x)))


def test_gradient_reaches_the_input_through_a_frozen_restorer(registered):
    # an attack on the rain ascends the depth loss through the fixed restorer
    restorer = kpn.create_model("test_brighten")
    depth_model = create_model("lapdepth_r18", pretrained=True)  # fresh: zero input gradient
    model = KPNDepth(depth_model, restorer).eval()
    x = torch.rand(1, 3, 32, 48, requires_grad=True)
    model(x).mean().backward()  # fills .grad of whatever needs one: the weights must get none
    (expected,) = torch.autograd.grad(depth_model(restorer(x)).mean(), x)
    assert x.grad.abs().sum() > 0
    torch.testing.assert_close(x.grad, expected)
    assert all(p.grad is None for p in restorer.parameters())


def test_unfrozen_restorer_trains():
    restorer = Brighten()
    model = KPNDepth(create_model("lapdepth_r18"), restorer, freeze_restorer=False).train()
    model(torch.rand(2, 3, 32, 48)).mean().backward()
    assert restorer.conv.weight.grad is not None and restorer.training


def test_from_checkpoints_round_trip(tmp_path, registered):
    torch.manual_seed(1)
    depth_model, restorer = create_model("lapdepth_r18"), kpn.create_model("test_brighten")
    depth_path = save_checkpoint(tmp_path / "depth", model_state(depth_model) | {"step": 1})
    restorer_path = save_checkpoint(tmp_path / "restorer", model_state(restorer) | {"step": 1})
    loaded = KPNDepth.from_checkpoints(depth_path, restorer_path).eval()
    x = torch.rand(1, 3, 32, 48)
    expected = KPNDepth(depth_model, restorer).eval()(x)
    torch.testing.assert_close(loaded(x), expected)


def test_checkpoint_errors(tmp_path):
    r18 = save_checkpoint(tmp_path / "a", model_state(create_model("lapdepth_r18")) | {"step": 1})
    state = torch.load(r18, weights_only=True)
    state["model"] = "lapdepth_r50"  # weights of one architecture, name of another
    torch.save(state, tmp_path / "wrong.pt")
    with pytest.raises(CheckpointError, match="lapdepth_r50"):
        KPNDepth.from_checkpoints(tmp_path / "wrong.pt")
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(r18.read_bytes()[:1000])
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        KPNDepth.from_checkpoints(truncated)
    with pytest.raises(CheckpointError, match="no file"):
        KPNDepth.from_checkpoints(tmp_path / "missing.pt")


def test_shape_mismatch_errors():
    model = KPNDepth(create_model("lapdepth_r18"), nn.Conv2d(3, 1, 1))
    with pytest.raises(ValueError, match="restorer"):
        model(torch.rand(1, 3, 32, 32))
    with pytest.raises(ValueError, match=r"x: expected shape \(B, 3, H, W\)"):
        model(torch.rand(1, 1, 32, 32))


def test_registry_unregister():
    kpn.MODELS.register("test_brighten")(Brighten)
    kpn.MODELS.unregister("test_brighten")
    assert "test_brighten" not in kpn.list_models()
    with pytest.raises(ValueError, match="unknown"):
        kpn.MODELS.unregister("test_brighten")
