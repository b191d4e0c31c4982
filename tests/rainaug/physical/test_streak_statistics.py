"""The streak layer against Marshall-Palmer, the camera and Garg & Nayar, written out here.

Two numbers a driving engineer can check on a frame: how many streaks are visible one by one,
and how much the rain makes pixels vary. Both are computed here from the laws alone (drop
sizes, fall speeds, the pinhole and thin lens, tau/T photometry) and compared with what the
renderer draws at KITTI's size, within 30 %, at 2 and 5 ms and 10 and 100 mm/h. The streaks
counted one by one are the drops within `STREAKS_FAR` (wider than a pixel: each is a blob of
its own); the variance is every drop's, the far grain's included, in front of a wall.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy import ndimage
from scipy.special import erf

from rainaug.physics import Camera, physical_rain, sample_physical

H, W, WALL = 375, 1242, 30.0  # a frame of KITTI's size, a wall 30 m away
VISIBLE = 0.02  # a drop is visible alone where it covers 2 % of a pixel: ~3 DN at 0.6 contrast
NEAR, FAR, STREAKS_FAR = 0.1, 4.0, 2.0


def _laws(rate: float):
    """Drop sizes D (m), their weights N(D) dD (per m^3) and fall speeds (m/s), D >= 1 mm."""
    d = np.linspace(1.0, 6.0, 400)  # mm
    lam = 4.1 * rate**-0.21  # Marshall-Palmer
    n = 8000.0 * np.exp(-lam * d) * (d[1] - d[0])
    v = 9.65 - 10.3 * np.exp(-0.6 * d)  # Atlas et al.
    return d * 1e-3, n, v


def _footprint(cam: Camera, d, z, length):
    """A drop's blur sigma (size and thin-lens defocus, focus at infinity) and its peak and
    squared integral of the normalised footprint: a line of ``length`` px blurred by sigma."""
    f, f_m = cam.focal, cam.focal_length_m
    defocus = f_m**2 / (z * cam.f_number * cam.pixel_pitch)
    sigma = np.maximum(np.hypot(f * d / z, defocus) / 4, 0.42)  # a bilinear splat: ~0.42
    s = math.sqrt(2) * sigma
    gauss = lambda t: np.exp(-(t**2) / (2 * s**2)) / (math.sqrt(2 * math.pi) * s)  # noqa: E731
    phi = 0.5 * (1 + erf(length / (s * math.sqrt(2))))
    along = 2 * (length * (phi - 0.5) - s**2 * (gauss(0) - gauss(length))) / length**2
    across = 1 / (2 * math.sqrt(math.pi) * sigma)
    peak = erf(length / (2 * math.sqrt(2) * sigma)) / length / (math.sqrt(2 * math.pi) * sigma)
    return peak, along * across


def expected(rate: float, exposure: float):
    """Visible streaks per frame and the per-pixel variance of the coverage, from the laws."""
    cam = Camera()
    d, n, v = _laws(rate)
    z = np.geomspace(NEAR, FAR, 600)[:, None]
    dz = np.gradient(z[:, 0])[:, None]
    length = np.maximum(exposure * cam.focal * v / z, 1e-3)  # px, falling straight down
    area = (math.pi / 4) * (cam.focal * d / z) ** 2  # px^2: tau/T summed over the streak
    peak, squared = _footprint(cam, d, z, length)
    per_pixel = n * z**2 / cam.focal**2 * dz  # drops per px^2 of image at each (Z, D)
    visible = (per_pixel * H * W * (area * peak >= VISIBLE) * (z <= STREAKS_FAR)).sum()
    variance = (per_pixel * area**2 * squared).sum()
    # beyond `far`: sub-pixel streaks over L + 1 pixels, to the wall
    zg = np.geomspace(FAR, WALL, 600)[:, None]
    dzg = np.gradient(zg[:, 0])[:, None]
    lg = exposure * cam.focal * v / zg
    areag = (math.pi / 4) * (cam.focal * d / zg) ** 2
    variance += (n * zg**2 / cam.focal**2 * dzg * areag**2 / (lg + 1)).sum()
    return visible, variance


def rendered(rate: float, exposure: float, frames: int = 2):
    img = torch.full((frames, 3, H, W), 0.2)
    depth = torch.full((frames, 1, H, W), WALL)
    params = sample_physical(frames, rain_rate=rate, exposure=exposure, wind=0.0,
                             generator=torch.Generator().manual_seed(5))  # fmt: skip
    layers = physical_rain(img, depth, params, return_layers=True)
    drops = -torch.log1p(-layers["streaks"].double())  # the drawn drops' coverage
    coverage = drops + layers["grain"].double()
    near = physical_rain(img, depth, params, return_layers=True, far=STREAKS_FAR)["streaks"]
    visible = [ndimage.label(frame[0].numpy() >= VISIBLE)[1] for frame in near]
    return float(np.mean(visible)), float(coverage.var(dim=(1, 2, 3)).mean())


@pytest.mark.parametrize(("rate", "exposure"), [(10, 0.002), (100, 0.002), (10, 0.005),
                                                (100, 0.005)])  # fmt: skip
def test_visible_streaks_and_pixel_variance_follow_the_laws(rate, exposure):
    want_visible, want_variance = expected(rate, exposure)
    got_visible, got_variance = rendered(rate, exposure)
    assert got_visible == pytest.approx(want_visible, rel=0.3)
    assert got_variance == pytest.approx(want_variance, rel=0.3)
