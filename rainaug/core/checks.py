"""Input checks for the rainaug ops: each error names the argument, what was expected and got."""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import Tensor

Scalar = float | int | Tensor


# What each rank of an image tensor means, as the errors spell it.
RANK_SHAPES = {4: "(B, C, H, W)", 3: "(C, H, W)", 2: "(H, W)"}


def check_image(
    img: object,
    name: str = "img",
    channels: tuple[int, ...] | None = (1, 3),
    ranks: tuple[int, ...] = (4,),
) -> Tensor:
    """The one image check of rainaug, kpn and depth: each error names ``name``.

    A floating-point tensor (a uint8 batch would be read as 0-255 values) of one of ``ranks``
    (4: ``(B, C, H, W)``; kornia's augmentations also take ``(C, H, W)`` and ``(H, W)``), with
    one of ``channels`` channels (None: any) when batched, at least 1x1, and with pixels (not
    on the ``meta`` device). The pixel values are checked apart (`check_pixels`).
    """
    if not isinstance(img, Tensor):
        raise TypeError(f"{name}: expected a torch.Tensor image, got {type(img).__name__}")
    if not img.is_floating_point():
        raise TypeError(
            f"{name}: expected a float image in [0, 1], got {img.dtype} (a floating-point "
            "tensor; a uint8 image: divide it by 255)"
        )
    single = channels is not None and len(channels) == 1
    if img.ndim not in ranks or (single and img.ndim == 4 and img.shape[1] != channels[0]):
        shapes = [RANK_SHAPES[rank] for rank in ranks]
        if single:  # one channel count: spell it, (B, 3, H, W)
            shapes = [s.replace("C", str(channels[0])) for s in shapes]
        wanted = " or ".join([", ".join(shapes[:-1]), shapes[-1]] if len(shapes) > 1 else shapes)
        raise ValueError(f"{name}: expected shape {wanted}, got {tuple(img.shape)}")
    if channels is not None and img.ndim == 4 and img.shape[1] not in channels:
        raise ValueError(
            f"{name}: expected {channels} channels, got {img.shape[1]} ({tuple(img.shape)})"
        )
    if img.shape[-2] == 0 or img.shape[-1] == 0:
        raise ValueError(f"{name}: expected an image of at least 1x1, got {tuple(img.shape)}")
    if img.is_meta:
        raise ValueError(f"{name}: a meta tensor has no pixels; give a real device")
    return img


def check_augmentation_input(input: object, depth: object = None) -> None:
    """What a kornia augmentation of ours accepts, checked before kornia's own reshaping.

    `check_image` at kornia's ranks (a 2-D tensor is one grey image), and a depth map, when
    given, as a tensor with values.
    """
    if isinstance(input, np.ndarray):  # the augmentations that take numpy convert it first
        raise TypeError("input: expected a tensor (this augmentation takes no numpy images)")
    check_image(input, "input", channels=None, ranks=(4, 3, 2))
    if depth is not None and not isinstance(depth, Tensor):
        raise TypeError(
            f"depth: expected a (B, 1, H, W) tensor in metres, got {type(depth).__name__}"
        )
    if isinstance(depth, Tensor) and depth.is_meta:
        raise ValueError("depth: a meta tensor has no values to rain in front of; give a device")


def host_array(value: object) -> np.ndarray:
    """``value`` as a numpy array on the host, without a device sync for host data.

    A CPU tensor is viewed, not copied (no dispatched op reads it); a tensor on an accelerator
    costs one device-to-host copy. Sizes and value checks of the rain parameters are computed from
    this host copy, so the device never has to be waited for.
    """
    if isinstance(value, Tensor):
        value = value.detach()
        if value.dtype in (torch.float16, torch.bfloat16):
            value = value.float()
        return value.cpu().numpy()
    return np.asarray(value)


# Input may overshoot [0, 1] by this much (a bicubic resize does, by about 0.15) and is then
# only clamped, as kornia's intensity augmentations clamp; beyond it, it is an error.
UNIT_RANGE_SLACK = 0.5


def should_validate(validate: bool | None, img: Tensor) -> bool:
    """``validate``, or for None: check CPU input (no device to wait for), not accelerator input.

    None is also False while ``torch.compile``, ``torch.export`` or ``torch.jit.trace`` traces: a
    graph cannot branch on pixel values.
    """
    if validate is None:
        tracing = torch.compiler.is_compiling() or torch.jit.is_tracing()
        return img.device.type == "cpu" and not tracing
    return bool(validate)


def check_pixels(img: Tensor, validate: bool | None, name: str = "img") -> None:
    """`check_unit_range` where `should_validate` says so: the one pixel check of every model."""
    if should_validate(validate, img):
        check_unit_range(img, name)


def check_unit_range(img: Tensor, name: str = "img") -> None:
    """Raise if any pixel is NaN or infinite, or the values are not on a [0, 1] scale.

    Values up to `UNIT_RANGE_SLACK` outside [0, 1] pass (augmentations clamp their output); a
    0-255 image fails with a hint. One device-to-host copy: a sync on an accelerator.
    """
    if img.numel() == 0:
        return
    # widened before stacking: under CPU autocast, stacking float16 scalars raises
    lo, hi = torch.stack([v.double() for v in torch.aminmax(_in_memory_order(img))]).tolist()
    if lo >= -UNIT_RANGE_SLACK and hi <= 1 + UNIT_RANGE_SLACK:  # False for NaN too
        return
    if not bool(torch.isfinite(img).all()):
        raise ValueError(f"{name}: expected finite pixel values, got NaN or inf")
    hint = " (a 0-255 image? divide it by 255)" if hi > 2 else ""
    raise ValueError(
        f"{name}: expected pixel values in [0, 1] (up to {UNIT_RANGE_SLACK} beyond it pass), "
        f"got range [{lo:.4g}, {hi:.4g}]{hint}"
    )


def _in_memory_order(img: Tensor) -> Tensor:
    """``img`` with its dims permuted into memory order (contiguous where it is dense).

    A reduction then reads channels-last input in place; torch would first copy it to NCHW.
    """
    order = sorted(range(img.ndim), key=lambda dim: -img.stride(dim))
    permuted = img.permute(order)
    return permuted if permuted.is_contiguous() else img


def batch_param(value: Scalar, name: str, batch: int, like: Tensor) -> Tensor:
    """A float or a ``(B,)``/``(1,)`` tensor as ``(B, 1, 1, 1)`` on ``like``'s device and dtype."""
    if isinstance(value, Tensor):
        if value.ndim > 1 or (value.ndim == 1 and value.shape[0] not in (1, batch)):
            raise ValueError(
                f"{name}: expected a float or a ({batch},) tensor, got {tuple(value.shape)}"
            )
        value = value.to(device=like.device, dtype=like.dtype)
        return value.reshape(-1, 1, 1, 1).expand(batch, 1, 1, 1)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"{name}: expected a float or a tensor, got {type(value).__name__}")
    if not math.isfinite(value):
        raise ValueError(f"{name}: expected a finite number, got {value}")
    return torch.full((batch, 1, 1, 1), float(value), device=like.device, dtype=like.dtype)


def check_mask(mask: object, name: str, like: Tensor) -> Tensor:
    """A ``(B, 1, H, W)`` mask of ``like``'s shape as ``like``'s dtype, refused by name."""
    if not isinstance(mask, Tensor):
        raise TypeError(f"{name}: expected a (B, 1, H, W) tensor, got {type(mask).__name__}")
    if tuple(mask.shape) != tuple(like.shape):
        raise ValueError(
            f"{name}: expected shape {tuple(like.shape)} like depth, got {tuple(mask.shape)}"
        )
    return mask.to(like.dtype)


def host_floats(value: Scalar, name: str, batch: int) -> np.ndarray:
    """A float or a ``(B,)``/``(1,)`` tensor as a ``(B,)`` float64 array on the host."""
    if isinstance(value, Tensor):
        if value.ndim > 1 or (value.ndim == 1 and value.shape[0] not in (1, batch)):
            raise ValueError(
                f"{name}: expected a float or a ({batch},) tensor, got {tuple(value.shape)}"
            )
    elif isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"{name}: expected a float or a tensor, got {type(value).__name__}")
    return np.broadcast_to(host_array(value).astype(np.float64).reshape(-1), (batch,))


def batch_size_of(*values: Scalar) -> int:
    """The batch size implied by per-sample parameters (1 when all are scalars)."""
    sizes = {v.numel() for v in values if isinstance(v, Tensor) and v.ndim == 1}
    sizes.discard(1)
    if len(sizes) > 1:
        raise ValueError(
            f"per-sample parameters disagree on the batch size: got sizes {sorted(sizes)}"
        )
    return sizes.pop() if sizes else 1


def integer_param(
    value: Scalar, name: str, batch: int, low: int, high: int | None = None
) -> np.ndarray:
    """A ``(B,)`` int64 host array of integer values in ``[low, high]``; fractional values raise.

    Checked on the host (`host_array`), so a CPU tensor or a number costs no device sync.
    """
    host = host_array(value)
    if host.ndim > 1 or (host.ndim == 1 and host.size not in (1, batch)):
        raise ValueError(f"{name}: expected an int or a ({batch},) tensor, got {host.shape}")
    if host.dtype == np.bool_:
        raise TypeError(f"{name}: expected an int, got a bool tensor")
    if np.issubdtype(host.dtype, np.floating) and not np.all(host == np.round(host)):
        raise ValueError(f"{name}: expected integer values, got {host.tolist()}")
    ints = np.broadcast_to(host.astype(np.int64).reshape(-1), (batch,)).copy()
    if ints.size and (ints.min() < low or (high is not None and ints.max() > high)):
        bound = f"[{low}, {high}]" if high is not None else f">= {low}"
        raise ValueError(
            f"{name}: expected values in {bound}, got range [{ints.min()}, {ints.max()}]"
        )
    return ints
