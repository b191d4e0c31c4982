"""Drops on the lens or windshield: refracting spherical caps that show the scene upside down.

A drop resting on the glass in front of the camera is far nearer than anything in focus, so its
outline is a soft disc; light through it is refracted as by a small fisheye lens, so the disc
shows a shrunken, inverted view of the scene around it (Roser & Geiger, ICCV Workshops 2009;
Halimeh & Roser, IV 2009, model such drops as spherical sections). Per drop of centre c and
radius r, a pixel p inside the disc shows the scene at ``c - m (p - c)``: inverted, and ``m``
times wider than the drop (``magnification``, 2-6 for drops a few millimetres across). The
view through the drops is blurred by ``blur`` px; the outline is a disc softened over the same
width; overlapping drops average their views.

Fast: each drop is a fixed-size patch (static, from the largest radius), all sampled by one
``grid_sample`` per batch and added into the image by one scatter. Differentiable in the image
and every drop parameter (centre, radius, magnification, blur, opacity).

Examples:
    >>> from rainaug.lens.sampling import sample_lens_drops
    >>> img = torch.rand(2, 3, 96, 320)
    >>> params = sample_lens_drops(2, 96, 320, count=(3, 6))
    >>> lens_drops(img, params).shape
    torch.Size([2, 3, 96, 320])
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor

from rainaug.core.checks import check_image, check_unit_range, host_array, should_validate
from rainaug.core.dtypes import compute_dtype
from rainaug.lens.params import LensDropParams

__all__ = ["lens_drops"]


def lens_drops(
    img: Tensor,
    params: LensDropParams,
    *,
    return_alpha: bool = False,
    max_radius: float | None = None,
    validate: bool | None = None,
) -> Tensor | dict[str, Tensor]:
    """Put refracting drops on the lens in front of ``img``.

    Args:
        img: images in [0, 1].
        params: the drops (`sample_lens_drops`).
        return_alpha: also return ``alpha``, the share of each pixel the drops cover.
        max_radius: the largest radius any drop may have, px (sizes the patches: static shapes
            for ``torch.compile``); None: read from ``params`` on the host.
        validate: check the pixels (None: on CPU input only).

    Shape:
        - img: ``(B, C, H, W)``; Output: the same; ``alpha``: ``(B, 1, H, W)``.

    Examples:
        >>> img = torch.zeros(1, 3, 64, 64)
        >>> img[..., :32, :] = 1.0  # bright above, dark below
        >>> one = LensDropParams(
        ...     x=torch.tensor([[32.0]]), y=torch.tensor([[40.0]]), radius=torch.tensor([[10.0]]),
        ...     magnification=torch.tensor([[3.0]]), blur=torch.tensor([0.5]),
        ...     opacity=torch.tensor([1.0]))
        >>> out = lens_drops(img, one)
        >>> bool(out[0, 0, 45, 32] > 0.9)  # below the centre the drop shows the sky: inverted
        True
    """
    check_image(img)
    if not isinstance(params, LensDropParams):
        raise TypeError(f"params: expected LensDropParams, got {type(params).__name__}")
    if params.x.shape[0] != img.shape[0]:
        raise ValueError(f"params: expected batch size {img.shape[0]}, got {params.x.shape[0]}")
    if should_validate(validate, img):
        check_unit_range(img)
    on_host = all(v.device.type == "cpu" for v in params.to_dict().values())
    if on_host and not torch.compiler.is_compiling():  # free to read: the sizes below need it
        params.check_values()
    if max_radius is None:
        max_radius = float(host_array(params.radius).max(initial=0.0))
    dtype = compute_dtype(img.dtype)
    x = img.to(dtype)
    p = {f: v.to(device=img.device, dtype=dtype) for f, v in params.to_dict().items()}
    widest_blur = float(host_array(params.blur).max(initial=0.3))  # a host copy: no device sync
    half = math.ceil(max_radius + 5 * max(widest_blur, 0.3)) + 1  # the soft edge's tail: < 1 %
    # a drop shows the scene m times wider than itself: the view samples it every m px, so it
    # comes from the scene shrunk by up to m / 2 (no aliasing, and far less to blur)
    present = host_array(params.magnification)[host_array(params.radius) > 0]
    shrink = int(min(8, max(1, float(present.min()) // 2))) if present.size else 1
    blur_size = 2 * math.ceil(3 * max(widest_blur, 0.3)) + 1
    views, alpha, index = _drop_patches(x, p, half, blur_size, shrink)
    mixed, cover = _composite(x, views, alpha, index)
    output = torch.lerp(x, mixed, cover).clamp(0, 1).to(img.dtype)
    return {"output": output, "alpha": cover.to(img.dtype)} if return_alpha else output


def _drop_patches(x: Tensor, p: dict[str, Tensor], half: int, blur_size: int, shrink: int = 1):
    """Each drop's patch: its refracted view ``(B, C, K, S, S)``, alpha and flat pixel indices."""
    batch, _, height, width = x.shape
    offsets = torch.arange(-half, half + 1, device=x.device, dtype=x.dtype)
    cx, cy = p["x"][..., None, None], p["y"][..., None, None]  # (B, K, 1, 1)
    cols = cx.detach().round() + offsets.view(1, 1, 1, -1)  # (B, K, 1, S)
    rows = cy.detach().round() + offsets.view(1, 1, -1, 1)  # (B, K, S, 1)
    dx, dy = cols - cx, rows - cy
    distance = torch.sqrt(dx**2 + dy**2 + 1e-12)
    softness = p["blur"].view(-1, 1, 1, 1).clamp(min=0.3)
    radius = p["radius"][..., None, None]
    inside = torch.sigmoid((radius - distance) / softness) * (radius > 0)
    on_image = (cols >= 0) & (cols < width) & (rows >= 0) & (rows < height)
    alpha = p["opacity"].view(-1, 1, 1, 1) * inside * on_image
    magnification = p["magnification"][..., None, None]
    # inverted, m times wider; a drop is a fisheye: a view wider than the frame is squeezed
    # into it (tanh towards the borders), not cut off or repeated
    sample_x = _fisheye(cx - magnification * dx, width).expand_as(alpha)
    sample_y = _fisheye(cy - magnification * dy, height).expand_as(alpha)
    grid = torch.stack(((sample_x + 0.5) / width * 2 - 1, (sample_y + 0.5) / height * 2 - 1), -1)
    small = F.avg_pool2d(x, shrink, ceil_mode=True) if shrink > 1 else x
    blurred = _blurred(small, p["blur"], blur_size)  # the grid is normalised: any size
    size = 2 * half + 1
    flat_grid = grid.reshape(batch, -1, size, 2)  # the K patches stacked: one call a batch
    views = F.grid_sample(blurred, flat_grid, align_corners=False, padding_mode="border")
    index = (rows.clamp(0, height - 1) * width + cols.clamp(0, width - 1)).long()
    return views.view(batch, -1, *alpha.shape[1:]), alpha, index.expand_as(alpha)


def _fisheye(coordinate: Tensor, size: int) -> Tensor:
    """Coordinates beyond the frame squeezed into it: ``c + h tanh((x - c) / h)``, h = size / 2.

    Near the frame's centre it is the identity to first order; a drop's far view lands on the
    borders smoothly.
    """
    half = size / 2
    return (size - 1) / 2 + half * torch.tanh((coordinate - (size - 1) / 2) / half)


def _blurred(x: Tensor, blur: Tensor, size: int) -> Tensor:
    """The image as the drops see it: a Gaussian of each sample's ``blur`` px (at least 0.3).

    Separable, replicate border, the taps computed here: kornia's ``gaussian_blur2d`` reads a
    per-sample sigma on the host (a device sync per call).
    """
    batch, channels, height, width = x.shape
    offsets = torch.arange(size, device=x.device, dtype=x.dtype) - size // 2
    sigma = blur.clamp(min=0.3).view(-1, 1)
    taps = torch.exp(-0.5 * (offsets / sigma) ** 2)
    taps = (taps / taps.sum(-1, keepdim=True)).repeat_interleave(channels, 0)  # (B*C, size)
    pad = size // 2
    flat = F.pad(x.reshape(1, batch * channels, height, width), (pad, pad, pad, pad), "replicate")
    flat = F.conv2d(flat, taps.view(-1, 1, 1, size), groups=batch * channels)
    flat = F.conv2d(flat, taps.view(-1, 1, size, 1), groups=batch * channels)
    return flat.view_as(x).to(x.dtype)  # autocast runs the convolutions in its own dtype


def _composite(x: Tensor, views: Tensor, alpha: Tensor, index: Tensor):
    """Average the overlapping drops' views per pixel; coverage ``min(1, sum alpha)``."""
    batch, channels, height, width = x.shape
    flat_index = index.flatten(1)
    weight = torch.zeros(batch, height * width, device=x.device, dtype=x.dtype)
    weight = weight.scatter_add(1, flat_index, alpha.flatten(1))
    colour = torch.zeros(batch, channels, height * width, device=x.device, dtype=x.dtype)
    spread = flat_index[:, None].expand(-1, channels, -1)
    colour = colour.scatter_add(2, spread, (views * alpha[:, None]).flatten(2))
    mixed = (colour / weight[:, None].clamp_min(1e-6)).view_as(x)
    return mixed, weight.clamp(max=1).view(batch, 1, height, width)
