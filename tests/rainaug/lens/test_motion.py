"""Lens water over a clip: drops that stay, slide by their size, are blown and wiped away."""

from __future__ import annotations

import pytest
import torch

from rainaug.lens import LensDropsAug, sample_lens_drops
from rainaug.lens.motion import SLIDE_RADIUS, drops_at, drops_over, water_flux
from rainaug.lens.params import LensDropParams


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


def placed(x, y, radius, magnification=None) -> LensDropParams:
    """Drops at given places: one sample, (1, K) fields."""
    row = lambda values: torch.tensor([values], dtype=torch.float64)  # noqa: E731
    magnification = magnification or [10.0] * len(x)
    return LensDropParams(row(x), row(y), row(radius), row(magnification),
                          torch.tensor([2.0]), torch.tensor([0.9]))  # fmt: skip


def test_touching_drops_merge_keeping_their_volume_at_its_centre():
    drops = placed([50.0, 60.0, 200.0], [40.0, 40.0, 40.0], [6.0, 5.0, 8.0])
    (frame,) = drops_over(drops, torch.zeros(1, 3), [0.0])
    radius = frame.radius[0]
    assert radius[1] == 0 and radius[2] == 8.0  # the smaller joined; the far one stayed
    assert torch.isclose(radius[0], torch.tensor(6.0**3 + 5.0**3, dtype=torch.float64) ** (1 / 3))
    centre = (6.0**3 * 50 + 5.0**3 * 60) / (6.0**3 + 5.0**3)
    assert torch.isclose(frame.x[0, 0], torch.tensor(centre, dtype=torch.float64))
    # a wider cap is a flatter lens: magnification ~ 1 / contact radius
    assert torch.isclose(frame.magnification[0, 0], 10.0 * 6.0 / radius[0])


def test_crowded_glass_merges_without_losing_water():
    g = torch.Generator().manual_seed(0)
    drops = placed((torch.rand(40, generator=g) * 100).tolist(),
                   (torch.rand(40, generator=g) * 60).tolist(),
                   (3 + torch.rand(40, generator=g) * 7).tolist())  # fmt: skip
    frames = drops_over(drops, torch.zeros(1, 40), [0.0, 0.1, 0.2])
    for frame in frames:
        assert torch.isclose((frame.radius**3).sum(), (drops.radius**3).sum())
    counts = [int((f.radius > 0).sum()) for f in frames]
    assert counts[0] < 40 and counts == sorted(counts, reverse=True)


def test_a_lone_drop_grows_by_the_rain_it_catches_and_slides_faster():
    drops = placed([50.0], [10.0], [SLIDE_RADIUS])
    frames = drops_over(drops, torch.zeros(1, 1), [0.0, 0.5, 1.0], grow=4.0, slide=20.0)
    assert [round(float(f.radius[0, 0]), 6) for f in frames] == [20.0, 22.0, 24.0]
    # speed in proportion to the radius at each step: 20 px/s, then 22 px/s
    assert torch.isclose(frames[2].y[0, 0], torch.tensor(10.0 + 0.5 * 20 + 0.5 * 22.0,
                                                         dtype=torch.float64))  # fmt: skip
    assert water_flux(25.0, 0.0) == pytest.approx(25 / 3.6e6)  # standing: the rain's own flux


def test_drops_over_refuses_bad_growth_and_unordered_times():
    drops = placed([50.0], [10.0], [5.0])
    with pytest.raises(ValueError, match="grow: expected px/s >= 0"):
        drops_over(drops, torch.zeros(1, 1), [0.0], grow=-1.0)
    with pytest.raises(ValueError, match="times: expected increasing"):
        drops_over(drops, torch.zeros(1, 1), [0.2, 0.1])


def test_an_empty_slot_stays_empty_while_the_glass_collects_rain():
    drops = placed([50.0, 200.0], [10.0, 10.0], [5.0, 0.0])  # the second slot holds no drop
    frames = drops_over(drops, torch.zeros(1, 2), [0.0, 1.0], grow=3.0)
    assert frames[1].radius[0, 1] == 0 and frames[1].radius[0, 0] == 8.0
