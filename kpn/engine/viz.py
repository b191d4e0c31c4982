"""Image grids written as PNG, without plotting dependencies."""

from __future__ import annotations

from pathlib import Path

import torch
from kornia.io import write_image
from torch import Tensor


def write_grid(path: str | Path, columns: list[Tensor]) -> Path:
    """One row per sample, one column per ``(B, 3, H, W)`` tensor in [0, 1]; written as PNG.

    Examples:
        >>> import tempfile, os
        >>> path = os.path.join(tempfile.mkdtemp(), "g.png")
        >>> out = write_grid(path, [torch.rand(2, 3, 4, 4)] * 3)
        >>> out.name
        'g.png'
    """
    if not columns or any(c.ndim != 4 or c.shape[1] != 3 for c in columns):
        raise ValueError(
            f"columns: expected (B, 3, H, W) tensors, got {[tuple(c.shape) for c in columns]}"
        )
    grid = torch.cat([torch.cat(list(c.float().clamp(0, 1)), dim=-2) for c in columns], dim=-1)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_image(path, (grid * 255).round().to(torch.uint8).cpu())
    return path
