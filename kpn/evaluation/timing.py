"""Inference timing: the paper's milliseconds per 1238x374 image, best of several runs."""

from __future__ import annotations

import time

import torch
from torch import Tensor, nn

from kpn.evaluation.protocol import KITTI_EVAL_SIZE


@torch.no_grad()
def ms_per_image(
    model: nn.Module,
    size: tuple[int, int] = KITTI_EVAL_SIZE,
    device: torch.device | str = "cpu",
    repeats: int = 3,
    image: Tensor | None = None,
    warmup: bool = True,
) -> float:
    """Best-of-``repeats`` inference time of one image, in milliseconds.

    ``image`` (``(1, 3, H, W)``) is timed when given: adaptive models decide on the content, so
    time them on a real (rainy) image; otherwise a random ``size`` image. ``warmup=False``
    skips the untimed first call (for models that take seconds per image, where its one-time
    costs are lost in the noise and the call itself is what a run cannot afford).
    """
    x = torch.rand(1, 3, *size, device=device) if image is None else image.to(device)
    sync = torch.cuda.synchronize if torch.device(device).type == "cuda" else (lambda: None)
    return best_ms(lambda: (model(x), sync()), repeats, warmup)


def best_ms(run, repeats: int = 3, warmup: bool = True) -> float:
    """Best-of-``repeats`` wall-clock time of ``run()`` in ms, after one warm-up call."""
    if warmup:
        run()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return 1e3 * best
