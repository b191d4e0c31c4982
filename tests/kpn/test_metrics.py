"""PSNR and SSIM against scikit-image; the losses against their formulas."""

import itertools

import numpy as np
import pytest
import torch
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

from kpn.metrics import psnr, ssim
from kpn.training.losses import dlkpn_loss, restoration_loss, weighted_l1


def pair(seed=0, batch=3):
    g = torch.Generator().manual_seed(seed)
    clean = torch.rand(batch, 3, 40, 52, generator=g, dtype=torch.float64)
    noisy = (clean + 0.1 * torch.randn(clean.shape, generator=g, dtype=torch.float64)).clamp(0, 1)
    return noisy, clean


def test_psnr_matches_skimage_per_image():
    noisy, clean = pair()
    ours = psnr(noisy, clean, reduction="none")
    ref = [
        peak_signal_noise_ratio(c.numpy(), n.numpy(), data_range=1)
        for n, c in zip(noisy, clean, strict=True)
    ]
    np.testing.assert_allclose(ours.numpy(), ref, rtol=1e-5)
    assert float(psnr(noisy, clean)) == pytest.approx(np.mean(ref), rel=1e-5)


def test_masked_psnr_scores_the_masked_pixels_only():
    noisy, clean = pair(seed=4, batch=2)
    mask = torch.rand(2, 1, *clean.shape[-2:], generator=torch.Generator().manual_seed(0)) < 0.3
    ours = psnr(noisy, clean, reduction="none", mask=mask)
    for b in range(2):
        picked = mask[b, 0].numpy()  # the same pixels in every channel
        ref = peak_signal_noise_ratio(
            clean[b].numpy()[:, picked], noisy[b].numpy()[:, picked], data_range=1
        )
        assert float(ours[b]) == pytest.approx(ref, rel=1e-6)
    with pytest.raises(ValueError, match="mask: expected at least one pixel"):
        psnr(noisy, clean, mask=torch.zeros_like(mask))
    with pytest.raises(TypeError, match="mask: expected a boolean"):
        psnr(noisy, clean, mask=mask.double())


def test_ssim_matches_skimage_per_image():
    noisy, clean = pair(1)
    ours = ssim(noisy, clean, reduction="none")
    ref = [
        structural_similarity(
            c.permute(1, 2, 0).numpy(),
            n.permute(1, 2, 0).numpy(),
            channel_axis=2,
            data_range=1,
            gaussian_weights=True,
            sigma=1.5,
            use_sample_covariance=False,
        )
        for n, c in zip(noisy, clean, strict=True)
    ]
    np.testing.assert_allclose(ours.numpy(), ref, rtol=1e-5)


def test_losses_follow_their_formulas():
    noisy, clean = pair(2)
    expected = (noisy - clean).abs().mean() + 0.2 * (1 - ssim(noisy, clean))
    torch.testing.assert_close(restoration_loss(noisy, clean), expected)
    stages = {"om": noisy, "of": clean}
    torch.testing.assert_close(dlkpn_loss(stages, clean), 0.4 * restoration_loss(noisy, clean))
    assert float(dlkpn_loss(stages, clean, layer1_target=noisy)) == pytest.approx(0.0, abs=1e-9)


def test_shape_mismatch():
    with pytest.raises(ValueError, match="target"):
        psnr(torch.rand(1, 3, 16, 16), torch.rand(1, 3, 16, 17))


def test_weighted_l1_is_the_weighted_mean_and_weights_only_the_final_stage():
    noisy, clean = pair(seed=2, batch=2)
    weight = 1 + 4 * torch.rand(2, 1, *clean.shape[-2:], dtype=torch.float64)
    error = (noisy - clean).abs()
    total = sum(
        float(weight[b, 0, i, j]) * float(error[b, c, i, j])
        for b, c, i, j in itertools.product(*map(range, error.shape))
    )
    expected = total / (float(weight.sum()) * clean.shape[1])
    assert float(weighted_l1(noisy, clean, weight)) == pytest.approx(expected, rel=1e-5)
    uniform = torch.ones(1, dtype=torch.float64)
    torch.testing.assert_close(weighted_l1(noisy, clean, uniform), (noisy - clean).abs().mean())
    stages = {"om": noisy, "of": clean}  # of is perfect: the weight must change nothing
    torch.testing.assert_close(dlkpn_loss(stages, clean, weight=weight), dlkpn_loss(stages, clean))


def test_luma_psnr_and_ssim_follow_the_benchmarks_matlab_convention():
    """8-bit images, MATLAB rgb2ycbcr's Y (scikit-image's), PSNR/SSIM on Y as PReNet scores."""
    from skimage.color import rgb2ycbcr

    noisy, clean = pair(batch=2)
    for i in range(2):
        as_saved = [(x[i].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
                    for x in (noisy, clean)]  # fmt: skip
        y_noisy, y_clean = (rgb2ycbcr(x)[..., 0] for x in as_saved)  # Y in [16, 235]
        expected_psnr = peak_signal_noise_ratio(y_clean, y_noisy, data_range=255)
        expected_ssim = structural_similarity(y_clean, y_noisy, data_range=255,
                                              gaussian_weights=True, sigma=1.5,
                                              use_sample_covariance=False)  # fmt: skip
        got_psnr = psnr(noisy[i : i + 1], clean[i : i + 1], channel="y")
        got_ssim = ssim(noisy[i : i + 1], clean[i : i + 1], channel="y")
        assert float(got_psnr) == pytest.approx(expected_psnr, abs=1e-9)
        assert float(got_ssim) == pytest.approx(expected_ssim, abs=1e-8)
    # luma is not RGB: a colour shift the eye barely sees in Y scores higher on it
    shifted = clean.clone()
    shifted[:, 2] = (shifted[:, 2] + 0.1).clamp(0, 1)
    assert float(psnr(shifted, clean, channel="y")) > float(psnr(shifted, clean)) + 5


def test_luma_needs_rgb_and_a_known_channel():
    with pytest.raises(ValueError, match="channel: expected one of"):
        psnr(torch.rand(1, 3, 8, 8), torch.rand(1, 3, 8, 8), channel="Y")
    with pytest.raises(ValueError, match="needs RGB"):
        ssim(torch.rand(1, 1, 16, 16), torch.rand(1, 1, 16, 16), channel="y")
