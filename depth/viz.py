"""Depth figures without plotting dependencies: colour-mapped depth beside images, as PNG."""

from __future__ import annotations

import math
from pathlib import Path

import torch
from torch import Tensor

from kpn.engine.viz import write_grid

# Anchor colours of matplotlib's "magma" map at 0, 1/4, 1/2, 3/4, 1 (dark = far, bright = near).
_MAGMA = (
    (0.001, 0.000, 0.014),
    (0.232, 0.060, 0.438),
    (0.716, 0.215, 0.475),
    (0.987, 0.536, 0.382),
    (0.987, 0.991, 0.750),
)
MIN_VISIBLE_DEPTH = 1.0  # m: log depth is normalised between 1 m and max_depth


def colorize(depth: Tensor, max_depth: float = 80.0) -> Tensor:
    """Map depth ``(B, 1, H, W)`` to RGB ``(B, 3, H, W)`` by log depth; invalid (<= 0) is black.

    Examples:
        >>> colorize(torch.tensor([[[[1.0, 80.0, 0.0]]]])).shape
        torch.Size([1, 3, 1, 3])
    """
    if depth.ndim != 4 or depth.shape[1] != 1:
        raise ValueError(f"depth: expected (B, 1, H, W), got {tuple(depth.shape)}")
    depth = depth.float()
    log_depth = torch.log(depth.clamp(MIN_VISIBLE_DEPTH, max_depth) / MIN_VISIBLE_DEPTH)
    level = 1 - log_depth / math.log(max_depth / MIN_VISIBLE_DEPTH)  # 0 far, 1 near
    anchors = torch.tensor(_MAGMA, device=depth.device)
    position = level.clamp(0, 1) * (len(_MAGMA) - 1)
    low = position.floor().long().clamp(max=len(_MAGMA) - 2)
    weight = position - low
    rgb = torch.lerp(anchors[low[:, 0]], anchors[low[:, 0] + 1], weight[:, 0, ..., None])
    return torch.where(depth > 0, rgb.permute(0, 3, 1, 2), 0.0)


def depth_figure(
    path: str | Path, panels: list[Tensor], names: list[str], max_depth: float = 80.0
) -> Path:
    """Write a grid: one row per sample, one column per panel (images, or depth colour-mapped).

    ``names`` label the columns in the printed/logged description only (no text is drawn).
    """
    if len(panels) != len(names):
        raise ValueError(f"names: expected {len(panels)} names, got {len(names)}")
    columns = [p.float().clamp(0, 1) if p.shape[1] == 3 else colorize(p, max_depth) for p in panels]
    return write_grid(path, columns)
