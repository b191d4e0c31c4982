"""Eigen et al. depth metrics, per image then averaged over images, and a streaming accumulator."""

from __future__ import annotations

import torch
from torch import Tensor

METRIC_NAMES = ("abs_rel", "sq_rel", "rmse", "rmse_log", "log10", "a1", "a2", "a3")
# Crops as fractions of (H, W): rows top..bottom, cols left..right (Garg et al.; Eigen et al.).
CROPS = {
    "garg": (0.40810811, 0.99189189, 0.03594771, 0.96405229),
    "eigen": (0.3324324, 0.91351351, 0.03594771, 0.96405229),
}


def valid_mask(gt: Tensor, min_depth: float, max_depth: float, crop: str | None) -> Tensor:
    """Finite ground truth inside ``(min_depth, max_depth)`` and inside the crop."""
    mask = torch.isfinite(gt) & (gt > min_depth) & (gt < max_depth)
    if crop is None:
        return mask
    if crop not in CROPS:
        raise ValueError(f"crop: expected None or one of {sorted(CROPS)}, got {crop!r}")
    height, width = gt.shape[-2:]
    top, bottom, left, right = CROPS[crop]
    region = torch.zeros_like(mask)
    region[
        ..., int(top * height) : int(bottom * height), int(left * width) : int(right * width)
    ] = True
    return mask & region


def per_image_metrics(
    pred: Tensor,
    gt: Tensor,
    min_depth: float = 1e-3,
    max_depth: float = 80.0,
    crop: str | None = None,
) -> tuple[Tensor, Tensor]:
    """Each image's eight metrics over its valid pixels, and which images had any.

    Returns:
        ``values`` of shape ``(B, 8)`` in `METRIC_NAMES` order (float64; rows without a
        valid pixel are 0) and ``has_valid`` of shape ``(B,)``.

    Shape:
        - pred, gt: ``(B, 1, H, W)`` or ``(B, H, W)``.
    """
    for name, value in (("pred", pred), ("gt", gt)):
        if not isinstance(value, Tensor):
            raise TypeError(f"{name}: expected a torch.Tensor, got {type(value).__name__}")
    if pred.ndim not in (3, 4) or (pred.ndim == 4 and pred.shape[1] != 1):
        raise ValueError(f"pred: expected (B, 1, H, W) or (B, H, W), got {tuple(pred.shape)}")
    if pred.shape != gt.shape:
        raise ValueError(
            f"gt: expected the shape of pred {tuple(pred.shape)}, got {tuple(gt.shape)}"
        )
    mask = valid_mask(gt, min_depth, max_depth, crop).flatten(1)
    broken = mask & ~torch.isfinite(pred.detach().flatten(1))
    if bool(broken.any()):  # evaluation only: one host read; a NaN would poison every mean
        raise ValueError(
            f"pred: {int(broken.sum())} NaN or infinite predictions at valid pixels "
            "(a diverged model?)"
        )
    pred = pred.detach().double().clamp(min_depth, max_depth).flatten(1)
    pred = torch.where(mask, pred, 1.0)  # invalid pixels: harmless values (a NaN there too)
    gt = torch.where(mask, gt.detach().double().flatten(1), 1.0)
    count = mask.sum(1)

    def mean(x: Tensor) -> Tensor:
        return (x * mask).sum(1) / count.clamp_min(1)

    error = gt - pred
    log_error = torch.log(gt) - torch.log(pred)
    ratio = torch.maximum(gt / pred, pred / gt)
    values = torch.stack(
        [
            mean(error.abs() / gt),
            mean(error**2 / gt),
            mean(error**2).sqrt(),
            mean(log_error**2).sqrt(),
            mean((torch.log10(gt) - torch.log10(pred)).abs()),
            *(mean((ratio < 1.25**k).double()) for k in (1, 2, 3)),
        ],
        dim=1,
    )
    return values, count > 0


def eigen_metrics(
    pred: Tensor,
    gt: Tensor,
    min_depth: float = 1e-3,
    max_depth: float = 80.0,
    crop: str | None = None,
) -> dict[str, float]:
    """Eigen depth metrics: per image over valid pixels, then averaged over images.

    Valid pixels have finite gt in ``(min_depth, max_depth)`` (and inside ``crop``, ``"garg"`` or
    ``"eigen"``); predictions are clipped to ``[min_depth, max_depth]``. No median scaling. An
    image with no valid pixel is skipped and counted in ``n_skipped``; a NaN or infinite
    prediction at a valid pixel raises (it would make every mean NaN).

    Args:
        pred: predicted depth in metres.
        gt: ground-truth depth in metres (0 or NaN = missing).
        min_depth: lower depth bound.
        max_depth: upper depth bound.
        crop: None, ``"garg"`` or ``"eigen"``.

    Returns:
        ``abs_rel, sq_rel, rmse, rmse_log, log10, a1, a2, a3`` and ``n_images``, ``n_skipped``.

    Shape:
        - pred, gt: ``(B, 1, H, W)`` or ``(B, H, W)``.

    Examples:
        >>> gt = torch.full((1, 1, 4, 4), 10.0)
        >>> eigen_metrics(gt * 1.1, gt)["a1"]
        1.0
    """
    metrics = DepthMetrics(min_depth, max_depth, crop)
    metrics.update(pred, gt)
    return metrics.compute()


class DepthMetrics:
    """Streaming `eigen_metrics` over a loader; equal to one call on everything.

    Examples:
        >>> metrics = DepthMetrics()
        >>> for _ in range(2):
        ...     metrics.update(torch.full((2, 1, 4, 4), 9.0), torch.full((2, 1, 4, 4), 10.0))
        >>> round(metrics.compute()["abs_rel"], 3)
        0.1
    """

    def __init__(
        self, min_depth: float = 1e-3, max_depth: float = 80.0, crop: str | None = None
    ) -> None:
        self.min_depth, self.max_depth, self.crop = min_depth, max_depth, crop
        self.reset()

    def reset(self) -> None:
        """Forget everything seen."""
        # [sum of each metric (8), images with valid pixels, images skipped]
        self.totals = torch.zeros(len(METRIC_NAMES) + 2, dtype=torch.float64)

    def update(self, pred: Tensor, gt: Tensor) -> None:
        """Add a batch."""
        values, has_valid = per_image_metrics(pred, gt, self.min_depth, self.max_depth, self.crop)
        valid = has_valid.double()
        batch = torch.cat(
            [(values * valid[:, None]).sum(0), valid.sum()[None], (1 - valid).sum()[None]]
        )
        self.totals = self.totals + batch.cpu()

    def compute(self) -> dict[str, float]:
        """Averages over the images seen; raises if no image had a valid pixel."""
        n_images, n_skipped = int(self.totals[-2]), int(self.totals[-1])
        if n_images == 0:
            raise ValueError(f"gt: no image has a valid pixel ({n_skipped} images skipped)")
        means = (self.totals[: len(METRIC_NAMES)] / n_images).tolist()
        return dict(zip(METRIC_NAMES, means, strict=True)) | {
            "n_images": n_images,
            "n_skipped": n_skipped,
        }
