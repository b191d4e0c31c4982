"""The water film: a bounded smooth displacement, its patches, replay, bad input."""

from __future__ import annotations

import pytest
import torch

from rainaug.lens.film import water_film


def test_the_film_shifts_the_scene_by_at_most_its_strength_in_patches():
    ramp = torch.linspace(0, 1, 1242).view(1, 1, 1, -1).expand(2, 3, 64, 1242).contiguous()
    out = water_film(ramp, strength=3.0, seed=torch.tensor([1, 2]), coverage=0.5)
    shift = (out - ramp).abs() * 1241  # px along the ramp
    assert float(shift[..., 8:-8].max()) <= 3.0 + 1e-3
    moved = (shift[..., 8:-8] > 0.05).float().mean()
    assert 0.1 < float(moved) < 0.9  # patches of film, not the whole glass
    assert torch.equal(out, water_film(ramp, strength=3.0, seed=torch.tensor([1, 2])))
    assert not torch.equal(out[0], water_film(ramp, 3.0, torch.tensor([3, 2]))[0])


def test_gradients_reach_the_image_and_bad_settings_are_named():
    img = torch.rand(1, 1, 12, 40, dtype=torch.float64, requires_grad=True)
    torch.autograd.gradcheck(lambda x: water_film(x, 2.0, torch.tensor([0])), (img,))
    for kwargs, name in (({"strength": -1.0}, "strength"), ({"coverage": 2.0}, "coverage")):
        with pytest.raises(ValueError, match=name):
            water_film(img, **kwargs)
