"""Lens water over a clip: drops that stay, slide by their size, are blown and wiped away."""

from __future__ import annotations

import pytest
import torch

from rainaug.lens import LensDropsAug, sample_lens_drops
from rainaug.lens.motion import SLIDE_RADIUS, drops_at


def test_drops_land_stay_and_slide_by_their_size():
    drops = sample_lens_drops(1, 48, 160, count=(6, 6), generator=torch.Generator().manual_seed(0))
    arrival = torch.tensor([[0.0, 0.0, 0.2, 0.2, 0.4, 0.9]])
    at = drops_at(drops, arrival, 0.3, slide=20.0, airflow=50.0, speed_kmh=80.0)
    landed = at.radius > 0
    assert landed.tolist() == [[True, True, True, True, False, False]]
    since = (0.3 - arrival).clamp(min=0)
    assert torch.allclose(at.y, drops.y + 20.0 * drops.radius / SLIDE_RADIUS * since)
    assert torch.allclose(at.x, drops.x + 50.0 * 0.8 * since)  # blown sideways at 80 km/h


def test_the_wiper_clears_what_landed_before_each_sweep():
    drops = sample_lens_drops(1, 48, 160, count=(4, 4))
    arrival = torch.tensor([[0.0, 0.1, 0.6, 0.7]])
    before = drops_at(drops, arrival, 0.45, wiper_period=0.5)
    after = drops_at(drops, arrival, 0.75, wiper_period=0.5)
    assert (before.radius > 0).tolist() == [[True, True, False, False]]
    assert (after.radius > 0).tolist() == [[False, False, True, True]]
    with pytest.raises(ValueError, match="wiper_period"):
        drops_at(drops, arrival, 0.1, wiper_period=0.0)
    with pytest.raises(ValueError, match="arrival"):
        drops_at(drops, arrival[:, :2], 0.1)


def test_a_clip_keeps_its_drops_and_replays():
    aug = LensDropsAug.from_optics(count=(6, 10))
    clip = torch.rand(2, 4, 3, 48, 160)
    out = aug.sequence(clip, interval=0.1, speed_kmh=50.0)
    assert torch.equal(out, aug.sequence(clip, interval=0.1, speed_kmh=50.0, params=aug.last_views))
    static = clip[:, :1].expand(-1, 4, -1, -1, -1)
    settled = aug.last_views | {"arrival": torch.zeros_like(aug.last_views["arrival"])}
    still = aug.sequence(static, slide=0.0, airflow=0.0, params=settled)
    assert torch.equal(still[:, 0], still[:, 3])  # the same drops, unmoved: no flicker
    assert not torch.equal(still[:, 0], static[:, 0])  # and they are there
    with pytest.raises(ValueError, match="clip"):
        aug.sequence(clip[:, 0])
