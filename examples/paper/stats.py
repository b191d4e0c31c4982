"""95 % bootstrap intervals for Table 2: over held-out scenes, and over training seeds.

Every row of the table is a mean of per-image metrics. Its interval resamples the scenes (the
same resampled scenes for every row, so rows compare paired) and, for a row trained in several
seeds, the seeds too. A difference between two rows is "A beats B" only where the 95 % interval
of the paired difference excludes zero; otherwise the two are not distinguishable here.
"""

from __future__ import annotations

import torch
from torch import Tensor

RESAMPLES = 2000
LEVEL = 0.95


def resample_indices(
    scenes: int, seeds: int = 1, resamples: int = RESAMPLES, seed: int = 0
) -> tuple[Tensor, Tensor]:
    """Bootstrap draws: ``(resamples, scenes)`` scene indices and ``(resamples, seeds)`` seeds.

    Examples:
        >>> scene_idx, seed_idx = resample_indices(64, seeds=3, resamples=10)
        >>> scene_idx.shape, seed_idx.shape
        (torch.Size([10, 64]), torch.Size([10, 3]))
    """
    generator = torch.Generator().manual_seed(seed)
    scene_idx = torch.randint(scenes, (resamples, scenes), generator=generator)
    seed_idx = torch.randint(seeds, (resamples, seeds), generator=generator)
    return scene_idx, seed_idx


def bootstrap_means(values: Tensor, scene_idx: Tensor, seed_idx: Tensor) -> Tensor:
    """The mean of ``values`` under every bootstrap draw.

    Args:
        values: ``(seeds, scenes)`` per-image values (one row per training seed; one seed for
            a row that was not trained here).
        scene_idx: resampled scenes, ``(R, N)`` from `resample_indices`.
        seed_idx: resampled seeds, ``(R, S')`` from `resample_indices`; a row with fewer
            seeds takes them modulo its own count (a single-seed row ignores them).

    Shape:
        - values: ``(S, N)``; Output: ``(R,)``.

    Examples:
        >>> idx = resample_indices(4, resamples=5)
        >>> bootstrap_means(torch.ones(1, 4), *idx).tolist()
        [1.0, 1.0, 1.0, 1.0, 1.0]
    """
    seeds = values.shape[0]
    chosen_seeds = seed_idx[:, :seeds] % seeds  # (R, S)
    picked = values[chosen_seeds.unsqueeze(-1), scene_idx.unsqueeze(1)]  # (R, S, N)
    return picked.mean(dim=(1, 2))


def interval(draws: Tensor, level: float = LEVEL) -> tuple[float, float]:
    """The central ``level`` percentile interval of bootstrap ``draws``.

    Examples:
        >>> [round(v, 2) for v in interval(torch.arange(101.0))]
        [2.5, 97.5]
    """
    tail = (1 - level) / 2
    low, high = torch.quantile(draws.double(), torch.tensor([tail, 1 - tail], dtype=torch.double))
    return float(low), float(high)


def compare(a: Tensor, b: Tensor, lower_is_better: bool = True) -> dict[str, object]:
    """The paired difference ``a - b`` of two rows' bootstrap draws, and what it says.

    Returns:
        ``{"difference", "low", "high", "verdict"}`` with verdict ``"A beats B"``,
        ``"B beats A"`` or ``"not distinguishable here"``.

    Examples:
        >>> compare(torch.full((9,), 0.1), torch.full((9,), 0.3))["verdict"]
        'A beats B'
    """
    difference = a - b
    low, high = interval(difference)
    if low > 0 or high < 0:
        a_lower = high < 0
        verdict = "A beats B" if a_lower == lower_is_better else "B beats A"
    else:
        verdict = "not distinguishable here"
    return {"difference": float(difference.mean()), "low": low, "high": high, "verdict": verdict}
