"""Timing shared by the benchmarks."""

from __future__ import annotations

import time

import torch


def best_ms(run, repeats: int, device: str) -> float:
    """Best of ``repeats`` wall-clock times of ``run()`` in ms, after one warm-up, synchronised."""
    sync = torch.cuda.synchronize if str(device).startswith("cuda") else (lambda: None)
    run()
    sync()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        sync()
        best = min(best, time.perf_counter() - start)
    return 1e3 * best
