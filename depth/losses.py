"""Depth losses: scale-invariant log (SILog) and an optional gradient-matching term."""

from __future__ import annotations

import torch
from torch import Tensor

SILOG_VARIANCE_FOCUS = 0.85  # LapDepth/BTS lambda: 1 = fully scale-invariant, 0 = plain log RMSE
SILOG_SCALE = 10.0
MIN_VALID_DEPTH = 1e-3


def _check_pair(pred: Tensor, gt: Tensor) -> None:
    if pred.ndim != 4 or pred.shape[1] != 1:
        raise ValueError(f"pred: expected shape (B, 1, H, W), got {tuple(pred.shape)}")
    if gt.shape != pred.shape:
        raise ValueError(f"gt: expected shape {tuple(pred.shape)} like pred, got {tuple(gt.shape)}")


def silog_loss(pred: Tensor, gt: Tensor, variance_focus: float = SILOG_VARIANCE_FOCUS) -> Tensor:
    """``10 * sqrt(mean(g^2) - 0.85 * mean(g)^2)``, ``g = log(pred) - log(gt)``, over gt > 1e-3.

    Args:
        pred: predicted depth (positive).
        gt: ground truth; pixels <= 1e-3 or non-finite are ignored.
        variance_focus: the lambda weighting the mean term.

    Returns:
        Scalar loss over all valid pixels of the batch (0 when none is valid).

    Shape:
        - pred, gt: ``(B, 1, H, W)``.

    Examples:
        >>> gt = torch.rand(2, 1, 8, 8) * 50 + 1
        >>> round(float(silog_loss(gt * 2, gt)), 2)  # 10 * sqrt(0.15) * log(2)
        2.68
    """
    _check_pair(pred, gt)
    valid = torch.isfinite(gt) & (gt > MIN_VALID_DEPTH)
    g = torch.log(pred.clamp_min(MIN_VALID_DEPTH)) - torch.log(torch.where(valid, gt, 1.0))
    g = torch.where(valid, g, 0.0)
    count = valid.sum().clamp_min(1)
    mean_sq, mean = (g**2).sum() / count, g.sum() / count
    loss = SILOG_SCALE * torch.sqrt((mean_sq - variance_focus * mean**2).clamp_min(1e-12))
    return torch.where(valid.any(), loss, torch.zeros_like(loss))  # no valid pixel: exactly 0


def gradient_loss(pred: Tensor, gt: Tensor) -> Tensor:
    """Mean absolute difference of log-depth gradients (x and y) where both ends are valid.

    Shape:
        - pred, gt: ``(B, 1, H, W)``.
    """
    _check_pair(pred, gt)
    valid = torch.isfinite(gt) & (gt > MIN_VALID_DEPTH)
    diff = torch.log(pred.clamp_min(MIN_VALID_DEPTH)) - torch.log(torch.where(valid, gt, 1.0))
    total, count = pred.new_zeros(()), pred.new_zeros(())
    for dim in (-1, -2):
        both = valid.narrow(dim, 1, valid.shape[dim] - 1) & valid.narrow(
            dim, 0, valid.shape[dim] - 1
        )
        step = diff.diff(dim=dim).abs()
        total, count = total + (step * both).sum(), count + both.sum()
    return total / count.clamp_min(1)
