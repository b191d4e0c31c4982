"""SILog and the gradient loss against the formulas written out."""

import numpy as np
import pytest
import torch

from depth import gradient_loss, silog_loss


def test_silog_matches_formula():
    rng = np.random.default_rng(0)
    gt = rng.uniform(1, 80, (2, 1, 6, 7))
    gt[0, 0, :2] = 0  # ignored
    pred = gt * rng.uniform(0.8, 1.2, gt.shape) + 0.5
    valid = gt > 1e-3
    g = np.log(pred[valid]) - np.log(gt[valid])
    expected = 10 * np.sqrt(np.mean(g**2) - 0.85 * np.mean(g) ** 2)
    ours = silog_loss(torch.from_numpy(pred), torch.from_numpy(gt))
    assert float(ours) == pytest.approx(expected, rel=1e-10)


def test_silog_gradient_ignores_invalid_pixels():
    gt = torch.rand(1, 1, 5, 5) * 10 + 1
    gt[0, 0, 0] = 0
    pred = (torch.rand(1, 1, 5, 5) * 10 + 1).requires_grad_()
    silog_loss(pred, gt).backward()
    assert torch.all(pred.grad[0, 0, 0] == 0) and pred.grad[0, 0, 1:].abs().sum() > 0


def test_gradient_loss_is_scale_invariant_and_positive():
    gt = torch.rand(2, 1, 9, 9, dtype=torch.float64) * 30 + 2
    assert float(gradient_loss(gt * 3, gt)) == pytest.approx(0, abs=1e-12)
    assert float(gradient_loss(gt + torch.rand_like(gt), gt)) > 0


def test_shape_errors():
    with pytest.raises(ValueError, match="pred"):
        silog_loss(torch.rand(1, 3, 4, 4), torch.rand(1, 3, 4, 4))
    with pytest.raises(ValueError, match="gt"):
        silog_loss(torch.rand(1, 1, 4, 4), torch.rand(1, 1, 4, 5))


def test_silog_without_a_valid_pixel_is_exactly_zero_with_zero_gradient():
    pred = (torch.rand(2, 1, 4, 4) + 1).requires_grad_()
    loss = silog_loss(pred, torch.zeros(2, 1, 4, 4))
    loss.backward()
    assert float(loss) == 0.0 and not pred.grad.any()
