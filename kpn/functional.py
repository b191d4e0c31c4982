"""Per-pixel dilated filtering: every pixel gets its own K x K kernel (EfDeRain's ``KernelConv``).

``out[b, c, p] = sum_k kernels[b, c*K*K + k, p] * x_pad[b, c, p + dilation * offset_k]``, taps in
row-major order (``F.unfold``'s), zero padding ``dilation * (K // 2)``. Kernels of shape
``(B, C*K*K, H, W)`` are one per channel; ``(B, K*K, H, W)`` are shared by all channels.

Three formulations: ``"unfold"`` (the reference), ``"shift"`` (hand-differentiated sums of shifted
views: the fastest in eager torch and light in backward; under ``torch.compile`` the same sums as
fused expressions) and ``"conv"`` (each dilation's K*K
windows gathered by one grouped convolution with one-hot weights, then multiplied and summed:
a handful of standard ops, which is what ONNX Runtime runs fast; the shift formulation exports
as 36 slices per call and runs at a third of eager speed there).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor

IMPLEMENTATIONS = ("auto", "unfold", "shift", "conv")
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


def _conv(
    x: Tensor, kernels: Tensor, size: int, dilations: tuple[int, ...], shared: bool
) -> Tensor:
    """Windows by a one-hot grouped conv per dilation (im2col as a conv), times the kernels."""
    batch, channels, height, width = x.shape
    taps = size * size
    one_hot = torch.eye(taps, dtype=x.dtype, device=x.device).view(taps, 1, size, size)
    one_hot = one_hot.repeat(channels, 1, 1, 1)  # (C*K*K, 1, K, K): tap k of channel c
    weights = kernels.reshape(batch, 1 if shared else channels, taps, height, width)
    out = []
    for dilation in dilations:
        windows = F.conv2d(
            x, one_hot, padding=dilation * (size // 2), dilation=dilation, groups=channels
        )
        out.append((windows.view(batch, channels, taps, height, width) * weights).sum(2))
    return torch.cat(out, dim=1)


def _resolve(impl: str) -> str:
    """``"auto"``: ``"conv"`` while exporting to ONNX, ``"shift"`` otherwise (both measured)."""
    if impl not in IMPLEMENTATIONS:
        raise ValueError(f"impl: expected one of {IMPLEMENTATIONS}, got {impl!r}")
    if impl != "auto":
        return impl
    return "conv" if torch.onnx.is_in_onnx_export() else "shift"


def _unfold(x: Tensor, kernels: Tensor, size: int, dilation: int, shared: bool) -> Tensor:
    batch, channels, height, width = x.shape
    patches = F.unfold(x, size, dilation=dilation, padding=dilation * (size // 2))
    patches = patches.view(batch, channels, size * size, height, width)
    weights = kernels.view(batch, 1 if shared else channels, size * size, height, width)
    return (patches * weights).sum(2)


class _ShiftFilter(torch.autograd.Function):
    """Sums of K*K shifted views times kernel slices, at one or more dilations, hand-differentiated.

    The image is padded once (for the largest dilation). Only the inputs are saved: memory stays
    O(input), not O(K*K * input). Two formulations of the same sums: eager torch accumulates in
    place (one output buffer, one kernel-gradient buffer: the fastest eager form), while under
    ``torch.compile`` every sum is written as one expression of shifted reads, which inductor
    fuses into a single loop per result (in place, the traced graph copied the buffer per tap).
    """

    @staticmethod
    def forward(ctx, x: Tensor, weights: Tensor, size: int, dilations: tuple[int, ...]) -> Tensor:
        ctx.save_for_backward(x, weights)
        ctx.size, ctx.dilations = size, dilations
        padded = _pad(x, max(dilations) * (size // 2))
        if torch.compiler.is_compiling():
            return _fused_forward(padded, weights, size, dilations)
        batch, channels, height, width = x.shape
        out = x.new_empty(batch, len(dilations), channels, height, width)
        for n, dilation in enumerate(dilations):
            for k, view in enumerate(_views(padded, size, dilation, max(dilations))):
                if k == 0:
                    torch.mul(view, weights[:, :, k], out=out[:, n])
                else:
                    out[:, n].addcmul_(view, weights[:, :, k])
        return out.view(batch, len(dilations) * channels, height, width)

    @staticmethod
    def backward(ctx, grad_out: Tensor):
        x, weights = ctx.saved_tensors
        size, dilations = ctx.size, ctx.dilations
        batch, channels, height, width = x.shape
        grad_out = grad_out.reshape(batch, len(dilations), channels, height, width)
        pad = max(dilations) * (size // 2)
        grad_x = grad_w = None
        fused = torch.compiler.is_compiling()
        if ctx.needs_input_grad[0]:
            backward_x = _fused_backward_x if fused else _inplace_backward_x
            grad_x = backward_x(grad_out, weights, size, dilations, pad)
        if ctx.needs_input_grad[1]:
            backward_w = _fused_backward_w if fused else _inplace_backward_w
            grad_w = backward_w(grad_out, _pad(x, pad), weights, size, dilations)
        return grad_x, grad_w, None, None


def _pad(x: Tensor, pad: int) -> Tensor:
    """Zero padding on all four sides; under compile through `_zero_pad`, kept as one op."""
    if pad and torch.compiler.is_compiling() and _zero_pad is not None:
        return _zero_pad(x, pad)
    return F.pad(x, (pad,) * 4)


def _zero_pad_eager(x: Tensor, pad: int) -> Tensor:
    # also the fake (shape) function; contiguous whatever the input's layout, so the strides the
    # compiler plans with are the ones it gets
    return F.pad(x, (pad,) * 4).contiguous()


# Why an opaque op: inductor inlines a plain F.pad into each of the 36 shifted reads of the fused
# sums as a masked load (an int64 index vector, two compares and a blend per tap and vector),
# which halves the compiled filter's speed (1238x374, 2 threads, `bench_kpn.py --only-roofline`:
# forward 5.7 ms, 3.3 ms with the op). As an op the padded image is written once: C channels,
# small beside the C*K*K kernels.
# torch.export keeps the op in its programs: load those with kpn imported (it registers it).
_zero_pad = None
if hasattr(torch.library, "custom_op"):  # torch >= 2.4; older torch pads inline
    _zero_pad = torch.library.custom_op("kpn::zero_pad", _zero_pad_eager, mutates_args=())
    _zero_pad.register_fake(_zero_pad_eager)


def _fused_forward(padded: Tensor, weights: Tensor, size: int, dilations: tuple[int, ...]):
    """The forward sums as expressions (no in-place): one fused loop each under compile."""
    outs = []
    for dilation in dilations:
        views = _views(padded, size, dilation, max(dilations))
        terms = [weights[:, :, k] * view for k, view in enumerate(views)]
        outs.append(sum(terms[1:], terms[0]))
    return torch.cat(outs, dim=1)


def _inplace_backward_x(grad_out, weights, size, dilations, pad):
    """Image gradient: every tap's ``grad * kernel`` added into its window of one padded buffer."""
    batch, _, channels, height, width = grad_out.shape
    grad_padded = grad_out.new_zeros(batch, channels, height + 2 * pad, width + 2 * pad)
    for n, dilation in enumerate(dilations):
        for k, view in enumerate(_views(grad_padded, size, dilation, max(dilations))):
            view.addcmul_(grad_out[:, n], weights[:, :, k])  # shared weights broadcast
    return grad_padded[..., pad : pad + height, pad : pad + width]


def _fused_backward_x(grad_out, weights, size, dilations, pad):
    """The same gradient as one sum of reads: ``sum grad[p - s] * kernel[p - s]`` over taps s."""
    height, width = grad_out.shape[-2:]
    grad_padded, weights_padded = F.pad(grad_out, (pad,) * 4), F.pad(weights, (pad,) * 4)
    terms = []
    for n, dilation in enumerate(dilations):
        for k in range(size * size):
            dy, dx = (dilation * (k // size - size // 2), dilation * (k % size - size // 2))
            rows, cols = slice(pad - dy, pad - dy + height), slice(pad - dx, pad - dx + width)
            terms.append(grad_padded[:, n, :, rows, cols] * weights_padded[:, :, k, rows, cols])
    return sum(terms[1:], terms[0])


def _inplace_backward_w(grad_out, padded, weights, size, dilations):
    """Kernel gradient accumulated in place; the first dilation writes each slot (no memset)."""
    shared = weights.shape[1] == 1 and grad_out.shape[2] > 1
    grad_w = torch.empty_like(weights)
    for n, dilation in enumerate(dilations):
        for k, view in enumerate(_views(padded, size, dilation, max(dilations))):
            slot = grad_w[:, :, k]
            if shared and n == 0:  # one kernel for all channels: its gradient sums over them
                torch.sum(grad_out[:, n] * view, 1, keepdim=True, out=slot)
            elif shared:
                slot.add_((grad_out[:, n] * view).sum(1, keepdim=True))
            elif n == 0:
                torch.mul(grad_out[:, n], view, out=slot)
            else:
                slot.addcmul_(grad_out[:, n], view)
    return grad_w


def _fused_backward_w(grad_out, padded, weights, size, dilations):
    """The kernel gradient of each tap as one sum over the dilations."""
    shared = weights.shape[1] == 1 and grad_out.shape[2] > 1
    taps = [[] for _ in range(size * size)]
    for n, dilation in enumerate(dilations):
        for k, view in enumerate(_views(padded, size, dilation, max(dilations))):
            term = grad_out[:, n] * view
            taps[k].append(term.sum(1, keepdim=True) if shared else term)
    return torch.stack([sum(terms[1:], terms[0]) for terms in taps], dim=2)


def _views(padded: Tensor, size: int, dilation: int, padded_for: int):
    """The K*K shifted windows at ``dilation`` of a tensor padded for dilation ``padded_for``."""
    offset = (padded_for - dilation) * (size // 2)
    height = padded.shape[-2] - 2 * padded_for * (size // 2)
    width = padded.shape[-1] - 2 * padded_for * (size // 2)
    for i in range(size):
        for j in range(size):
            top, left = offset + i * dilation, offset + j * dilation
            yield padded[..., top : top + height, left : left + width]


def _shift(
    x: Tensor, kernels: Tensor, size: int, dilations: tuple[int, ...], shared: bool
) -> Tensor:
    batch, channels, height, width = x.shape
    weights = kernels.reshape(batch, 1 if shared else channels, size * size, height, width)
    return _ShiftFilter.apply(x, weights, size, dilations)


def pixel_filter(x: Tensor, kernels: Tensor, dilation: int = 1, impl: str = "auto") -> Tensor:
    """Filter every pixel of ``x`` with its own (dilated) K x K kernel.

    Args:
        x: images.
        kernels: per-pixel kernels, one per channel (EfDeRain's layout, channel ``c*K*K + k``)
            or one shared by all channels; K odd, taps row-major like ``F.unfold``.
        dilation: spacing of the taps (>= 1).
        impl: ``"unfold"`` (the reference: materialises the K*K-fold patch stack), ``"shift"``
            (accumulates shifted views: far faster on CPU and light in backward; traced by
            ``torch.compile``, fused sums of shifted reads), ``"conv"``
            (one-hot grouped convs: the fast one in ONNX Runtime) or ``"auto"`` (``"conv"``
            while exporting to ONNX, ``"shift"`` otherwise: the fastest measured in each).

    Returns:
        The filtered images.

    Shape:
        - x: ``(B, C, H, W)``; kernels: ``(B, C*K*K, H, W)`` or ``(B, K*K, H, W)``.
        - Output: ``(B, C, H, W)``.

    Examples:
        >>> x = torch.rand(2, 3, 8, 8)
        >>> identity = torch.zeros(2, 9, 8, 8); identity[:, 4] = 1  # centre tap only
        >>> torch.allclose(pixel_filter(x, identity), x)
        True
    """
    impl = _resolve(impl)
    if isinstance(dilation, bool) or not isinstance(dilation, int) or dilation < 1:
        raise ValueError(f"dilation: expected an int >= 1, got {dilation!r}")
    size, shared = _kernel_size(x, kernels)
    kernels = kernels.to(x.dtype)
    if impl == "unfold":
        return _unfold(x, kernels, size, dilation, shared)
    if impl == "conv":
        return _conv(x, kernels, size, (dilation,), shared)
    return _shift(x, kernels, size, (dilation,), shared)


def pixel_filter_dilations(
    x: Tensor, kernels: Tensor, dilations: tuple[int, ...] = DEFAULT_DILATIONS, impl: str = "auto"
) -> Tensor:
    """The same kernels at several dilations, concatenated (r1 | r2 | r3 | r4) for a fusion conv.

    Shape:
        - Output: ``(B, len(dilations) * C, H, W)``.

    Examples:
        >>> pixel_filter_dilations(torch.rand(1, 3, 8, 8), torch.rand(1, 27, 8, 8)).shape
        torch.Size([1, 12, 8, 8])
    """
    impl = _resolve(impl)
    if not dilations or any(
        isinstance(d, bool) or not isinstance(d, int) or d < 1 for d in dilations
    ):
        raise ValueError(f"dilations: expected ints >= 1, got {dilations!r}")
    if impl == "unfold":
        return torch.cat([pixel_filter(x, kernels, d, impl) for d in dilations], dim=1)
    size, shared = _kernel_size(x, kernels)
    if impl == "conv":
        return _conv(x, kernels.to(x.dtype), size, tuple(dilations), shared)
    return _shift(x, kernels.to(x.dtype), size, tuple(dilations), shared)  # one fused pass
