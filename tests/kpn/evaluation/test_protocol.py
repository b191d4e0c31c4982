"""Held-out evaluation: the streak / elsewhere split of the PSNR and the table it prints."""

import pytest
import torch
from torch import nn

from kpn.evaluation.protocol import held_out_rain, quality, streak_mask
from kpn.evaluation.tables import format_table
from kpn.evaluation.timing import best_ms
from kpn.metrics import psnr


def test_quality_splits_the_psnr_into_streak_pixels_and_the_rest():
    clean = torch.rand(2, 3, 40, 64, generator=torch.Generator().manual_seed(0))
    layers = held_out_rain(clean, "rainkitti", return_layers=True)
    rainy, streaks = layers["output"], streak_mask(layers["rain"])
    assert 0 < float(streaks.float().mean()) < 1

    # A "restorer" that repairs the streak pixels exactly and nothing else.
    class Oracle(nn.Module):
        def forward(self, x):
            return torch.where(streaks, clean, x)

    scores = quality(Oracle(), rainy, clean, batch=2, streaks=streaks)
    assert scores["psnr_streaks"] == 120.0  # exact: the mse floor of 1e-12
    assert scores["psnr_rest"] == float(psnr(rainy, clean, mask=~streaks))
    assert scores["psnr"] > quality(None, rainy, clean)["psnr"]
    assert set(quality(None, rainy, clean)) == {"ssim", "psnr"}


def test_table_columns_follow_the_rows():
    plain = format_table([{"method": "a", "ssim": 0.5, "psnr": 20.0, "ms": 3.0}])
    assert plain.splitlines()[0] == "| method | SSIM | PSNR (dB) | ms / 1238×374 image |"
    rows = [
        {"method": "rainy", "ssim": 0.5, "psnr": 15.0, "psnr_streaks": 12.0, "psnr_rest": 16.0},
        {"method": "b", "ssim": 0.8, "psnr": 24.0, "psnr_streaks": 21.0, "psnr_rest": 25.0,
         "clean_psnr": 36.0},
    ]  # fmt: skip
    header, _, first, second = format_table(rows).splitlines()
    assert "on streaks (dB) | elsewhere (dB) | clean → restored PSNR (dB)" in header
    assert first == "| rainy | 0.500 | 15.00 | 12.00 | 16.00 | – | – |"
    assert second == "| b | 0.800 | 24.00 | 21.00 | 25.00 | 36.00 | – |"


@pytest.mark.parametrize(("warmup", "calls"), [(True, 3), (False, 2)])
def test_best_ms_warm_up_call_is_optional(warmup, calls):
    made = []
    best = best_ms(lambda: made.append(1), repeats=2, warmup=warmup)
    assert len(made) == calls and best >= 0
