"""Lens-drop optics against the thin-lens and water-lens formulas written out."""

from __future__ import annotations

import math

import pytest
import torch

from rainaug.lens import LensDropsAug, glass_defocus, lens_optics, sample_lens_drops
from rainaug.physics import Camera


def test_the_glass_blur_and_the_drop_magnification_are_the_formulas():
    cam = Camera(f_number=2.0)
    f_m = 721.5377 * 4.65e-6  # the lens' focal length: focal px x pitch
    assert glass_defocus(cam, 0.1) == pytest.approx(f_m**2 / (2.0 * 4.65e-6 * 0.1))
    assert glass_defocus(cam, 0.1) == pytest.approx(12.1, abs=0.1)  # the ~12 px the issue quotes
    ranges = lens_optics(cam, 0.1, drop_radius=(1.0, 2.5), contact_angle=(60.0, 90.0))
    focal_of = lambda a_mm, deg: a_mm * 1e-3 / math.sin(math.radians(deg)) / 0.33  # noqa: E731
    assert ranges["magnification"] == pytest.approx(
        (0.1 / focal_of(2.5, 60), 0.1 / focal_of(1, 90))
    )
    assert ranges["radius"] == pytest.approx((1e-3 * 721.5377 / 0.1, 2.5e-3 * 721.5377 / 0.1))
    assert ranges["blur"][0] == pytest.approx(glass_defocus(cam, 0.1) / 4)
    nearer = lens_optics(cam, 0.05)
    assert nearer["blur"][0] == pytest.approx(2 * ranges["blur"][0])  # blur ~ 1 / d


def test_optics_sized_drops_render_and_bad_input_names_the_argument():
    aug = LensDropsAug.from_optics(glass_distance=(0.08, 0.15))
    assert aug(torch.rand(2, 3, 64, 200)).shape == (2, 3, 64, 200)
    for kwargs, name in (({"glass_distance": 0.0}, "glass_distance"),
                         ({"drop_radius": (2.0, 1.0)}, "drop_radius"),
                         ({"contact_angle": (10.0, 120.0)}, "contact_angle")):  # fmt: skip
        with pytest.raises(ValueError, match=name):
            lens_optics(**kwargs)
    with pytest.raises(ValueError, match="count"):
        sample_lens_drops(1, 8, 8, count=(-1, 3))
