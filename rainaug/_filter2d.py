"""Per-sample ``filter2D`` with OpenCV's reflect-101 border: by FFT, or by scattering sparse drops.

The streak and Photoshop layers smear sparse noise with a per-sample kernel; which way is cheaper
depends on the device and on how sparse the noise is (`filter2d_reflect101` chooses).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor


def reflect101(index: Tensor, size: Tensor | int) -> Tensor:
    """Map any integer index into ``[0, size)`` by reflect-101 (``dcb|abcd|cba``, as OpenCV)."""
    size = torch.as_tensor(size, device=index.device)
    period = (2 * (size - 1)).clamp(min=1)
    index = index.abs() % period
    return torch.where(index >= size, period - index, index)


def fast_len(n: int) -> int:
    """Smallest m >= n whose only prime factors are 2, 3 and 5 (fast FFT sizes)."""
    while True:
        m = n
        for p in (2, 3, 5):
            while m % p == 0:
                m //= p
        if m == 1:
            return n
        n += 1


def pad_reflect101(x: Tensor, top: int, bottom: int, left: int, right: int) -> Tensor:
    """Reflect-101 padding of any width (torch's ``reflect`` needs pads smaller than the image)."""
    height, width = x.shape[-2:]
    if max(top, bottom) < height and max(left, right) < width:
        return F.pad(x, (left, right, top, bottom), mode="reflect")
    rows = reflect101(torch.arange(-top, height + bottom, device=x.device), height)
    cols = reflect101(torch.arange(-left, width + right, device=x.device), width)
    return x[..., rows, :][..., cols]


def filter2d_fft(x: Tensor, kernel: Tensor) -> Tensor:
    """Per-sample ``filter2D(x, kernel)``: correlation, anchor ``S // 2``, reflect-101, by FFT.

    The cost does not depend on the kernel size: one FFT of the padded image per sample. The
    correlation is computed as a convolution with the flipped kernel (no complex conjugate).
    The kernel's spectrum is taken in two passes, along the width over its S rows only, then
    along the height; the inverse goes along the height first and keeps only the H rows the
    output needs before the last pass (together about 15 % faster than ``rfft2``/``irfft2``).
    """
    (height, width), canvas = x.shape[-2:], kernel.shape[-1]
    anchor = canvas // 2
    far = canvas - 1 - anchor
    padded = pad_reflect101(x, anchor, far, anchor, far)
    rows, cols = fast_len(padded.shape[-2]), fast_len(padded.shape[-1])
    flipped = kernel.flip(-1, -2)[:, None]
    kernel_spectrum = torch.fft.fft(torch.fft.rfft(flipped, n=cols, dim=-1), n=rows, dim=-2)
    spectrum = torch.fft.rfft2(padded, s=(rows, cols)).mul_(kernel_spectrum)
    kept_rows = torch.fft.ifft(spectrum, dim=-2)[..., canvas - 1 : canvas - 1 + height, :]
    full = torch.fft.irfft(kept_rows, n=cols, dim=-1)
    return full[..., canvas - 1 : canvas - 1 + width]


# Scattering wins while a sample has fewer drop-tap pairs than this many per padded pixel (on two
# CPU cores: about 3 ns per scatter-add against 6.5 ns per pixel for the FFT path).
_SCATTER_PAIRS_PER_PIXEL = 2


def filter2d_reflect101(x: Tensor, kernel: Tensor) -> Tensor:
    """``filter2D`` by whichever way is cheaper: sparse drops scattered on the CPU, else the FFT.

    Scattering needs the drop and tap lists, free to read on the CPU only (on a GPU they would cost
    a device sync), and skips the zeros, so anything that needs a gradient (which also flows to its
    zeros) takes the FFT path.
    """
    if not can_scatter(x, kernel):
        return filter2d_fft(x, kernel)
    anchor, far = kernel.shape[-1] // 2, kernel.shape[-1] - 1 - kernel.shape[-1] // 2
    padded = pad_reflect101(x, anchor, far, anchor, far)[:, 0]
    drops, taps = sparse_rows(padded.flatten(1)), sparse_rows(kernel.flatten(1))
    pairs = max(len(d) * len(t) for d, t in zip(drops[0], taps[0], strict=True))
    if pairs > _SCATTER_PAIRS_PER_PIXEL * padded[0].numel():
        return filter2d_fft(x, kernel)
    return filter2d_scatter(drops, taps, padded.shape[-2:], kernel.shape[-1], x.shape[-2:])


def can_scatter(x: Tensor, kernel: Tensor) -> bool:
    """CPU input outside tracing, no gradient, not empty: the drop lists are free to read."""
    needs_grad = x.requires_grad or kernel.requires_grad
    on_host = x.device.type == "cpu" and not torch.compiler.is_compiling()
    return on_host and not needs_grad and len(x) > 0


def filter2d_scatter(drops, taps, padded_size, canvas, size) -> Tensor:
    """``filter2D`` of sparse noise: every drop of the reflect-padded noise adds the kernel.

    A drop at padded ``(i, j)`` reaches output ``(i - a, j - b)`` with weight ``kernel[a, b]``;
    the sums go onto an output canvas with an ``S - 1`` margin on each side (no index leaves it),
    whose middle ``H x W`` is the result. Exact zeros (drops and taps) cost nothing. One sample
    at a time: its index list (8 bytes a pair) stays small enough to reuse freed memory.

    Args:
        drops: the padded noise's nonzeros, per sample (`sparse_rows`).
        taps: the kernel's nonzeros, per sample.
        padded_size: ``(H + S - 1, W + S - 1)``.
        canvas: the kernel size S.
        size: the output size ``(H, W)``.

    Shape:
        - Output: ``(B, 1, H, W)``.
    """
    (height, width), padded_width = size, padded_size[1]
    out_height, out_width = padded_size[0] + canvas - 1, padded_width + canvas - 1
    out = drops[1][0].new_zeros(len(drops[0]), out_height * out_width)
    for row, drop_index, drop_value, tap_index, tap_value in zip(out, *drops, *taps, strict=True):
        rows, cols = drop_index // padded_width, drop_index % padded_width
        drop_at = (rows + canvas - 1) * out_width + cols + canvas - 1
        tap_shift = (tap_index // canvas) * out_width + tap_index % canvas
        index = (drop_at[:, None] - tap_shift[None, :]).flatten()
        row.scatter_add_(0, index, (drop_value[:, None] * tap_value[None, :]).flatten())
    out = out.view(-1, 1, out_height, out_width)
    return out[..., canvas - 1 : canvas - 1 + height, canvas - 1 : canvas - 1 + width]


def sparse_rows(values: Tensor) -> tuple[list[Tensor], list[Tensor]]:
    """Each row's nonzero entries: a list of column indices and one of values, one per row."""
    flat = values.reshape(-1).nonzero()[:, 0]  # flat: a third faster than row by row
    rows, cols = flat // values.shape[1], flat % values.shape[1]
    counts = torch.bincount(rows, minlength=len(values)).tolist()
    return list(cols.split(counts)), list(values.reshape(-1)[flat].split(counts))
