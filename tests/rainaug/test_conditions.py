"""RainyConditions: named light, replay, the night's darkness and noise, bad input."""

from __future__ import annotations

import pytest
import torch

from rainaug.conditions import MAX_GAIN, READ_NOISE, SHOT_NOISE, relight
from rainaug.physics import LIGHTS, RainyConditions


def scene():
    img, depth = torch.rand(2, 3, 48, 160), torch.full((2, 1, 48, 160), 12.0)
    depth[..., :12, :] = torch.inf
    return img, depth


def test_it_replays_and_every_light_renders():
    img, depth = scene()
    for light in LIGHTS:
        aug = RainyConditions(rain_rate=25, light=light, speed_kmh=80)
        out = aug(img, depth=depth)
        assert out.shape == img.shape and bool(((out >= 0) & (out <= 1)).all())
        assert torch.equal(out, aug(img, depth=depth, params=aug.last_params))


def test_night_is_darker_and_noisier_by_the_gain():
    flat = torch.full((1, 3, 48, 160), 0.5)
    night = relight(flat, LIGHTS["night"])
    assert float(night.max()) == pytest.approx(0.5 * 0.01 * MAX_GAIN, rel=1e-5)
    aug = RainyConditions(rain_rate=1.0, light="night", wet=False, lens=False)
    out = aug(flat, depth=torch.full((1, 1, 48, 160), 3.0))
    # shot and read noise at the night's gain: variance = shot x gain x signal + (read x gain)^2
    expected = (0.08 * MAX_GAIN * SHOT_NOISE + (READ_NOISE * MAX_GAIN) ** 2) ** 0.5
    assert float((out - night).std()) == pytest.approx(expected, rel=0.15)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"light": "twilight"}, "light"), ({"wet": "yes"}, "wet"), ({"rain_rate": -3.0}, "rain_rate")],
)
def test_bad_conditions_name_the_argument(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        RainyConditions(**kwargs)


def test_every_cue_runs_on_the_device_as_on_the_cpu(device):
    img, depth = scene()
    aug = RainyConditions(rain_rate=25.0, light="night", speed_kmh=60.0)
    torch.manual_seed(0)
    on_cpu = aug(img, depth=depth)
    again = aug(img.to(device), depth=depth.to(device), params=aug.last_params)
    assert again.device.type == device.type
    # the same drops, grain, road and lens drops (counter-based or from the stored draw)
    assert float((again.cpu() - on_cpu).abs().mean()) < 1e-3


def test_a_clip_keeps_its_rain_and_its_glass_and_replays():
    aug = RainyConditions(rain_rate=25.0, light="dusk", speed_kmh=50.0, spray=True)
    clip = torch.rand(1, 3, 3, 48, 160)
    depth = torch.full((1, 3, 1, 48, 160), 20.0)
    cars = torch.zeros_like(depth)
    cars[..., 20:35, 60:100] = 1.0
    out = aug.sequence(clip, depth=depth, vehicles=cars, wiper_period=0.15)
    assert out.shape == clip.shape
    again = aug.sequence(clip, depth=depth, vehicles=cars, wiper_period=0.15, params=aug.last_views)
    assert torch.equal(out, again)
    with pytest.raises(ValueError, match="vehicles"):
        aug.sequence(clip, depth=depth)
