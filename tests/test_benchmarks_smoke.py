"""The benchmarks run (one tiny repeat each); their figures are not checked: timing is no test."""

import importlib.util
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_rainaug


@pytest.mark.parametrize("method", bench_rainaug.METHODS)
def test_bench_rainaug_worker_runs(method):
    if method == "albumentations" and importlib.util.find_spec("albumentations") is None:
        pytest.skip("albumentations comes with the [bench] extra")
    row = bench_rainaug.worker(method, batch=1, repeats=1, device="cpu", warmup=1)
    assert row["method"] == method and row["images_per_s"] > 0
