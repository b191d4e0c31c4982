"""Restoration quality on [0, 1] images: PSNR and SSIM per image, averaged over the batch."""

from __future__ import annotations

import torch
from kornia.metrics import ssim as kornia_ssim
from torch import Tensor

SSIM_WINDOW = 11  # Wang et al.'s Gaussian window (sigma 1.5), as in skimage's gaussian_weights mode


def _check(pred: Tensor, target: Tensor) -> None:
    if pred.shape != target.shape or pred.ndim != 4:
        raise ValueError(
            f"target: expected the shape of pred {tuple(pred.shape)} (B, C, H, W), "
            f"got {tuple(target.shape)}"
        )


def psnr(
    pred: Tensor,
    target: Tensor,
    max_val: float = 1.0,
    reduction: str = "mean",
    mask: Tensor | None = None,
) -> Tensor:
    """Peak signal-to-noise ratio in dB, per image: ``10 log10(max^2 / mse)``.

    Args:
        pred: restored images.
        target: clean images.
        max_val: the dynamic range (1 for [0, 1] images).
        reduction: ``"mean"`` over the batch or ``"none"`` for ``(B,)``.
        mask: boolean pixels to score (e.g. where the rain streaks are), broadcastable to
            ``pred``; the mse is their mean. Every image needs at least one.

    Shape:
        - pred, target: ``(B, C, H, W)``; mask: e.g. ``(B, 1, H, W)``.

    Example:
        >>> x = torch.rand(2, 3, 16, 16)
        >>> round(float(psnr((x + 0.1).clamp(0, 1), x)), 0) >= 20
        True
    """
    _check(pred, target)
    dtype = torch.promote_types(pred.dtype, torch.float32)
    error = (pred.to(dtype) - target.to(dtype)) ** 2
    if mask is None:
        mse = error.flatten(1).mean(1)
    else:
        if mask.dtype != torch.bool:
            raise TypeError(f"mask: expected a boolean tensor, got {mask.dtype}")
        weight = mask.expand_as(error).flatten(1).to(dtype)
        count = weight.sum(1)
        if not bool((count > 0).all()):  # evaluation only: one host read
            raise ValueError("mask: expected at least one pixel per image, got an empty mask")
        mse = (error.flatten(1) * weight).sum(1) / count
    values = 10 * torch.log10(max_val**2 / mse.clamp_min(1e-12))
    return values.mean() if reduction == "mean" else values


def ssim(pred: Tensor, target: Tensor, max_val: float = 1.0, reduction: str = "mean") -> Tensor:
    """SSIM (11x11 Gaussian window, sigma 1.5) per image, via ``kornia.metrics.ssim``.

    Shape:
        - pred, target: ``(B, C, H, W)``.

    Example:
        >>> x = torch.rand(1, 3, 16, 16)
        >>> float(ssim(x, x))
        1.0
    """
    _check(pred, target)
    dtype = torch.promote_types(pred.dtype, torch.float32)  # float64 stays float64
    # "valid": the window never leaves the image, as in scikit-image (they agree to 1e-9)
    ssim_map = kornia_ssim(
        pred.to(dtype), target.to(dtype), SSIM_WINDOW, max_val=max_val, padding="valid"
    )
    values = ssim_map.flatten(1).mean(1)
    return values.mean() if reduction == "mean" else values
