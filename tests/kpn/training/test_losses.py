import pytest
import torch

from kpn.metrics import psnr, ssim
from kpn.training.losses import dlkpn_loss, restoration_loss
from kpn.training.recipes import recipe


def test_losses_take_a_training_prediction_that_overshoots():
    """Outputs are clamped in eval mode only: a bright streak can push a training one to 1.6."""
    target = torch.rand(2, 3, 16, 16)
    pred = (target * 1.6).requires_grad_()
    with pytest.raises(ValueError, match="pred: expected pixel values in"):
        ssim(pred, target)  # as an input it is refused, naming it
    loss = restoration_loss(pred, target) + dlkpn_loss({"of": pred, "om": pred}, target)
    loss = loss + recipe("prenet").loss({"of": pred}, target, None, None)
    loss.backward()
    assert torch.isfinite(loss) and torch.isfinite(pred.grad).all()


def test_metrics_validate_switch():
    x = torch.rand(1, 3, 16, 16)
    far = x + 2.0
    assert torch.isfinite(psnr(far, x, validate=False))
    with pytest.raises(ValueError, match="pred"):
        psnr(far, x, validate=True)
