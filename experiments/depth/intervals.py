"""The two depth experiments' table: per row and test, the mean Abs Rel and its 95 % interval."""

from __future__ import annotations

import sys
from pathlib import Path

import torch

# The bootstrap lives with the paper pipeline, under examples/ (examples/paper/stats.py).
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))
from paper.stats import bootstrap_means, interval, resample_indices


def interval_table(values: dict[str, dict[str, torch.Tensor]], scenes: int, seeds: int):
    """``{row: {test: [mean, low, high]}}`` and the bootstrap draws, paired across rows.

    ``values[row][test]`` is ``(seeds, scenes)`` per-image values (one seed for a row not trained).
    """
    idx = resample_indices(scenes, seeds=seeds)
    table, draws = {}, {}
    for row, tests in values.items():
        for test, per_image in tests.items():
            draws[row, test] = bootstrap_means(per_image, *idx)
            low, high = interval(draws[row, test])
            table.setdefault(row, {})[test] = [float(per_image.mean()), low, high]
    return table, draws


def print_table(table: dict, first: str) -> None:
    """The table as markdown, ``mean [low, high]`` per cell."""
    tests = list(next(iter(table.values())))
    print(f"| {first} | " + " | ".join(tests) + " |\n" + "|---" * (len(tests) + 1) + "|")
    for row, cells in table.items():
        text = [f"{m:.4f} [{lo:.4f}, {hi:.4f}]" for m, lo, hi in cells.values()]
        print(f"| {row} | " + " | ".join(text) + " |")
