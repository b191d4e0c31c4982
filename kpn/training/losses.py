"""Restoration losses: EfDeRain v3's L1 + 0.2 (1 - SSIM), and DLKPN's deep supervision."""

from __future__ import annotations

from torch import Tensor

from kpn.metrics import ssim

SSIM_WEIGHT = 0.2  # EfDeRain v3
FINAL_WEIGHT, LAYER1_WEIGHT = 0.6, 0.4  # DLKPN: most weight on Of, layer 1 supervised too


def restoration_loss(pred: Tensor, target: Tensor, weight: Tensor | None = None) -> Tensor:
    """``L1 + 0.2 * (1 - SSIM)``; with ``weight``, L1 is the weighted mean of ``|pred - target|``.

    Shape:
        - pred, target: ``(B, C, H, W)``; weight: broadcastable to them, e.g. ``(B, 1, H, W)``.
    """
    # A prediction in training may overshoot [0, 1] (outputs are clamped in eval mode only): the
    # loss pulls it back, so it is not refused as an input would be.
    similarity = ssim(pred, target, validate=False)
    return weighted_l1(pred, target, weight) + SSIM_WEIGHT * (1 - similarity)


def weighted_l1(pred: Tensor, target: Tensor, weight: Tensor | None = None) -> Tensor:
    """Mean ``|pred - target|``; with ``weight``, the weighted mean ``sum(w |d|) / sum(w)``.

    Shape:
        - pred, target: ``(B, C, H, W)``; weight: broadcastable to them, e.g. ``(B, 1, H, W)``.

    Examples:
        >>> import torch
        >>> pred, target = torch.zeros(1, 1, 1, 2), torch.tensor([[[[1.0, 3.0]]]])
        >>> float(weighted_l1(pred, target))
        2.0
        >>> float(weighted_l1(pred, target, torch.tensor([3.0, 1.0])))  # (3 * 1 + 1 * 3) / 4
        1.5
    """
    error = (pred - target).abs()
    if weight is None:
        return error.mean()
    weight = weight.expand_as(error)
    return (weight * error).sum() / weight.sum()


def dlkpn_loss(
    stages: dict[str, Tensor],
    target: Tensor,
    layer1_target: Tensor | None = None,
    weight: Tensor | None = None,
) -> Tensor:
    """``0.6 L(Of, target) + 0.4 L(Om, layer1_target or target)``.

    ``layer1_target`` gives layer 1 a stage target, e.g. RCFLane's ``o1`` (rain without darkening
    and fog), so that layer 1 learns the photometric part and layer 2 the streaks. ``weight``
    (per pixel, see `restoration_loss`) weights the final stage only: with a stage target,
    layer 1 is meant to keep the streaks.
    """
    om_target = target if layer1_target is None else layer1_target
    final = restoration_loss(stages["of"], target, weight)
    return FINAL_WEIGHT * final + LAYER1_WEIGHT * restoration_loss(stages["om"], om_target)
