"""Eigen metrics against an independent per-image numpy implementation."""

import numpy as np
import pytest
import torch

from depth import DepthMetrics, eigen_metrics
from depth.metrics import CROPS, METRIC_NAMES


def numpy_errors(gt: np.ndarray, pred: np.ndarray) -> list[float]:
    """The standard compute_errors formulas, written out for one image's valid pixels."""
    thresh = np.maximum(gt / pred, pred / gt)
    return [
        np.mean(np.abs(gt - pred) / gt),
        np.mean((gt - pred) ** 2 / gt),
        np.sqrt(np.mean((gt - pred) ** 2)),
        np.sqrt(np.mean((np.log(gt) - np.log(pred)) ** 2)),
        np.mean(np.abs(np.log10(gt) - np.log10(pred))),
        np.mean(thresh < 1.25),
        np.mean(thresh < 1.25**2),
        np.mean(thresh < 1.25**3),
    ]


def numpy_eigen(pred, gt, min_depth=1e-3, max_depth=80.0, crop=None):
    rows = []
    for p, g in zip(pred, gt, strict=True):
        p, g = p.reshape(g.shape[-2:]), g.reshape(g.shape[-2:])
        mask = np.isfinite(g) & (g > min_depth) & (g < max_depth)
        if crop is not None:
            h, w = g.shape
            top, bottom, left, right = CROPS[crop]
            region = np.zeros_like(mask)
            region[int(top * h) : int(bottom * h), int(left * w) : int(right * w)] = True
            mask &= region
        if mask.any():
            rows.append(numpy_errors(g[mask], np.clip(p[mask], min_depth, max_depth)))
    return dict(zip(METRIC_NAMES, np.mean(rows, axis=0), strict=True)), len(rows)


def random_batch(seed: int, batch=5, size=(30, 40)):
    rng = np.random.default_rng(seed)
    gt = rng.uniform(0.5, 90, (batch, 1, *size))
    gt[rng.random(gt.shape) < 0.3] = 0  # missing measurements
    gt[0, 0, 0, :5] = np.nan
    gt[1, 0, 1, :5] = np.inf
    pred = np.clip(gt * rng.uniform(0.7, 1.4, gt.shape) + rng.normal(0, 1, gt.shape), 1e-4, 100)
    pred = np.nan_to_num(pred, nan=10.0, posinf=10.0)
    return torch.from_numpy(pred), torch.from_numpy(gt)


@pytest.mark.parametrize("crop", [None, "garg", "eigen"])
@pytest.mark.parametrize("seed", [0, 1])
def test_matches_numpy(crop, seed):
    pred, gt = random_batch(seed)
    ours = eigen_metrics(pred, gt, crop=crop)
    ref, count = numpy_eigen(pred.numpy(), gt.numpy(), crop=crop)
    assert ours["n_images"] == count and ours["n_skipped"] == 5 - count
    for name in METRIC_NAMES:
        assert ours[name] == pytest.approx(ref[name], rel=1e-10, abs=1e-12), name


def test_all_invalid_images_are_skipped_and_counted():
    pred, gt = random_batch(2)
    gt[2] = 0
    gt[4] = float("nan")
    ours = eigen_metrics(pred, gt)
    ref, count = numpy_eigen(pred.numpy(), gt.numpy())
    assert ours["n_skipped"] == 2 and count == 3
    assert all(np.isfinite(ours[name]) for name in METRIC_NAMES)
    assert ours["rmse"] == pytest.approx(ref["rmse"])
    with pytest.raises(ValueError, match="no image"):
        eigen_metrics(pred[:1], torch.zeros_like(gt[:1]))


def test_streaming_equals_one_call():
    pred, gt = random_batch(3, batch=9)
    metrics = DepthMetrics(crop="garg")
    for i in range(0, 9, 4):
        metrics.update(pred[i : i + 4], gt[i : i + 4])
    assert metrics.compute() == pytest.approx(eigen_metrics(pred, gt, crop="garg"))


def test_perfect_prediction_and_clipping():
    gt = torch.rand(2, 1, 8, 8, dtype=torch.float64) * 70 + 5
    perfect = eigen_metrics(gt.clone(), gt)
    assert perfect["abs_rel"] == 0 and perfect["rmse"] == 0 and perfect["a1"] == 1
    clipped = eigen_metrics(torch.full_like(gt, 500.0), gt)  # clipped to 80 m
    assert clipped["rmse"] == pytest.approx(eigen_metrics(torch.full_like(gt, 80.0), gt)["rmse"])


def test_bad_inputs():
    with pytest.raises(ValueError, match="gt"):
        eigen_metrics(torch.rand(2, 1, 4, 4), torch.rand(2, 1, 4, 5))
    with pytest.raises(ValueError, match="pred"):
        eigen_metrics(torch.rand(4, 4), torch.rand(4, 4))
    with pytest.raises(ValueError, match="crop"):
        eigen_metrics(torch.rand(1, 1, 4, 4), torch.rand(1, 1, 4, 4), crop="kb")


def test_a_nan_prediction_at_a_valid_pixel_raises_instead_of_poisoning_the_means():
    gt = torch.full((2, 1, 4, 4), 10.0)
    pred = gt.clone()
    pred[1, 0, 2, 2] = float("nan")
    with pytest.raises(ValueError, match="pred: 1 NaN or infinite predictions at valid pixels"):
        eigen_metrics(pred, gt)
    gt[1, 0, 2, 2] = 0.0  # a missing gt pixel: its prediction is not scored
    assert eigen_metrics(pred, gt)["abs_rel"] == 0.0
