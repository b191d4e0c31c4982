"""Per-pixel dilated filtering: every pixel gets its own K x K kernel (EfDeRain's ``KernelConv``).

``out[b, c, p] = sum_k kernels[b, c*K*K + k, p] * x_pad[b, c, p + dilation * offset_k]``, taps in
row-major order (``F.unfold``'s), zero padding ``dilation * (K // 2)``. Kernels of shape
``(B, C*K*K, H, W)`` are one per channel; ``(B, K*K, H, W)`` are shared by all channels.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor

IMPLEMENTATIONS = ("auto", "unfold", "shift")
DEFAULT_DILATIONS = (1, 2, 3, 4)  # the paper's r = 0..3, read as rates r + 1 (EfDeRain)


def _kernel_size(x: Tensor, kernels: Tensor) -> tuple[int, bool]:
    """Check the pair and return ``(K, shared)``."""
    if not isinstance(x, Tensor) or not x.is_floating_point() or x.ndim != 4:
        got = f"{x.dtype} {tuple(x.shape)}" if isinstance(x, Tensor) else type(x).__name__
        raise TypeError(f"x: expected a float tensor (B, C, H, W), got {got}")
    if not isinstance(kernels, Tensor) or not kernels.is_floating_point() or kernels.ndim != 4:
        got = (
            f"{kernels.dtype} {tuple(kernels.shape)}"
            if isinstance(kernels, Tensor)
            else type(kernels).__name__
        )
        raise TypeError(f"kernels: expected a float tensor (B, C*K*K or K*K, H, W), got {got}")
    batch, channels = x.shape[:2]
    if kernels.shape[0] != batch or kernels.shape[-2:] != x.shape[-2:]:
        raise ValueError(
            f"kernels: expected batch {batch} and size {tuple(x.shape[-2:])} like x, "
            f"got {tuple(kernels.shape)}"
        )
    taps = kernels.shape[1]
    if taps % channels == 0 and _is_square(taps // channels):
        size, shared = math.isqrt(taps // channels), channels == 1
    elif _is_square(taps):
        size, shared = math.isqrt(taps), True
    else:
        raise ValueError(f"kernels: expected K*K or C*K*K (C = {channels}) channels, got {taps}")
    if size % 2 == 0:
        raise ValueError(
            f"kernels: expected an odd kernel size K, got K = {size} ({taps} channels)"
        )
    return size, shared


def _is_square(n: int) -> bool:
    return n > 0 and math.isqrt(n) ** 2 == n


def _unfold(x: Tensor, kernels: Tensor, size: int, dilation: int, shared: bool) -> Tensor:
    batch, channels, height, width = x.shape
    patches = F.unfold(x, size, dilation=dilation, padding=dilation * (size // 2))
    patches = patches.view(batch, channels, size * size, height, width)
    weights = kernels.view(batch, 1 if shared else channels, size * size, height, width)
    return (patches * weights).sum(2)


class _ShiftFilter(torch.autograd.Function):
    """Sum of K*K shifted views times kernel slices, with a hand-written backward.

    Forward accumulates in place into one output; backward writes each tap's kernel gradient
    into its slot and accumulates the image gradient into one padded buffer. Only the inputs are
    saved, so memory stays O(input) instead of O(K*K * input).
    """

    @staticmethod
    def forward(ctx, x: Tensor, weights: Tensor, size: int, dilation: int) -> Tensor:
        ctx.save_for_backward(x, weights)
        ctx.size, ctx.dilation = size, dilation
        padded = F.pad(x, (dilation * (size // 2),) * 4)
        out = None
        for k, view in enumerate(_views(padded, size, dilation, x.shape[-2:])):
            out = view * weights[:, :, k] if out is None else out.addcmul_(view, weights[:, :, k])
        return out

    @staticmethod
    def backward(ctx, grad_out: Tensor):
        x, weights = ctx.saved_tensors
        size, dilation = ctx.size, ctx.dilation
        pad = dilation * (size // 2)
        grad_x = grad_w = None
        if ctx.needs_input_grad[0]:
            grad_padded = grad_out.new_zeros(F.pad(x, (pad,) * 4).shape)
            for k, view in enumerate(_views(grad_padded, size, dilation, x.shape[-2:])):
                view.addcmul_(grad_out, weights[:, :, k])  # weights broadcast over shared channels
            grad_x = grad_padded[..., pad : pad + x.shape[-2], pad : pad + x.shape[-1]]
        if ctx.needs_input_grad[1]:
            grad_w = torch.empty_like(weights)
            padded = F.pad(x, (pad,) * 4)
            shared = weights.shape[1] == 1 and x.shape[1] > 1
            for k, view in enumerate(_views(padded, size, dilation, x.shape[-2:])):
                if shared:
                    torch.sum(grad_out * view, dim=1, keepdim=True, out=grad_w[:, :, k])
                else:
                    torch.mul(grad_out, view, out=grad_w[:, :, k])  # straight into its slot
        return grad_x, grad_w, None, None


def _views(padded: Tensor, size: int, dilation: int, shape: torch.Size):
    """The K*K shifted windows of a padded tensor, in row-major tap order."""
    height, width = shape
    for i in range(size):
        for j in range(size):
            yield padded[
                ..., i * dilation : i * dilation + height, j * dilation : j * dilation + width
            ]


def _shift(x: Tensor, kernels: Tensor, size: int, dilation: int, shared: bool) -> Tensor:
    batch, channels, height, width = x.shape
    weights = kernels.reshape(batch, 1 if shared else channels, size * size, height, width)
    return _ShiftFilter.apply(x, weights, size, dilation)


def pixel_filter(x: Tensor, kernels: Tensor, dilation: int = 1, impl: str = "auto") -> Tensor:
    """Filter every pixel of ``x`` with its own (dilated) K x K kernel.

    Args:
        x: images.
        kernels: per-pixel kernels, one per channel (EfDeRain's layout, channel ``c*K*K + k``)
            or one shared by all channels; K odd, taps row-major like ``F.unfold``.
        dilation: spacing of the taps (>= 1).
        impl: ``"unfold"`` (the reference: materialises the K*K-fold patch stack), ``"shift"``
            (accumulates shifted views: far faster on CPU and light in backward) or ``"auto"``
            (``"shift"``, the faster one measured).

    Returns:
        The filtered images.

    Shape:
        - x: ``(B, C, H, W)``; kernels: ``(B, C*K*K, H, W)`` or ``(B, K*K, H, W)``.
        - Output: ``(B, C, H, W)``.

    Example:
        >>> x = torch.rand(2, 3, 8, 8)
        >>> identity = torch.zeros(2, 9, 8, 8); identity[:, 4] = 1  # centre tap only
        >>> torch.allclose(pixel_filter(x, identity), x)
        True
    """
    if impl not in IMPLEMENTATIONS:
        raise ValueError(f"impl: expected one of {IMPLEMENTATIONS}, got {impl!r}")
    if isinstance(dilation, bool) or not isinstance(dilation, int) or dilation < 1:
        raise ValueError(f"dilation: expected an int >= 1, got {dilation!r}")
    size, shared = _kernel_size(x, kernels)
    kernels = kernels.to(x.dtype)
    if impl == "unfold":
        return _unfold(x, kernels, size, dilation, shared)
    return _shift(x, kernels, size, dilation, shared)


def pixel_filter_dilations(
    x: Tensor, kernels: Tensor, dilations: tuple[int, ...] = DEFAULT_DILATIONS, impl: str = "auto"
) -> Tensor:
    """The same kernels at several dilations, concatenated (r1 | r2 | r3 | r4) for a fusion conv.

    Shape:
        - Output: ``(B, len(dilations) * C, H, W)``.

    Example:
        >>> pixel_filter_dilations(torch.rand(1, 3, 8, 8), torch.rand(1, 27, 8, 8)).shape
        torch.Size([1, 12, 8, 8])
    """
    return torch.cat([pixel_filter(x, kernels, d, impl) for d in dilations], dim=1)
