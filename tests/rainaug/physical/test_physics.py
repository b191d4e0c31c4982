"""Physical rain: every law against its formula written out, the geometry of one drop, counts,
occlusion, photometry, replay, gradients, dtypes and bad input."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from rainaug import Camera, PhysicalRainAug, physical_rain, sample_physical
from rainaug import physics as P
from rainaug.physical import _drops as D
from tests.host_syncs import HostSyncCounter


def scene(batch=2, height=40, width=120, metres=30.0, dtype=torch.float32):
    generator = torch.Generator().manual_seed(0)
    img = torch.rand(batch, 3, height, width, generator=generator, dtype=dtype)
    return img, torch.full((batch, 1, height, width), metres, dtype=dtype)


# --- the laws ---------------------------------------------------------------------------------


@pytest.mark.parametrize("rate", [0.5, 10.0, 100.0])
def test_marshall_palmer_and_concentration_are_the_written_formulas(rate):
    lam = 4.1 * rate**-0.21
    assert P.slope(rate) == pytest.approx(lam)
    d = torch.tensor([0.0, 1.0, 2.5], dtype=torch.float64)
    assert torch.allclose(P.marshall_palmer(d, rate), 8000 * torch.exp(-lam * d))
    assert P.drop_concentration(rate) == pytest.approx(8000 / lam)
    # N0/Lambda exp(-Lambda d) is the integral of N(D) from d up
    grid = torch.linspace(1.0, 40.0, 20001, dtype=torch.float64)
    tail = float(torch.trapezoid(P.marshall_palmer(grid, rate), grid))
    assert P.drop_concentration(rate, 1.0) == pytest.approx(tail, rel=1e-4)


def test_fall_speed_is_atlas_and_zero_below_a_tenth_of_a_millimetre():
    d = torch.tensor([0.05, 0.5, 1.0, 2.0, 5.0], dtype=torch.float64)
    expected = 9.65 - 10.3 * np.exp(-0.6 * d.numpy())
    expected[0] = 0.0
    assert np.allclose(P.fall_speed(d).numpy(), expected)


@pytest.mark.parametrize(("rate", "back"), [(1, 1.18), (10, 11.6), (25, 28.2), (100, 105)])
def test_the_two_laws_give_back_the_rain_rate(rate, back):
    assert P.rain_rate_of(float(rate)) == pytest.approx(back, rel=0.01)


def test_extinction_and_circle_of_confusion_are_the_written_formulas():
    assert P.rain_extinction(25.0) == pytest.approx(0.312 * 25**0.67 / 1000)
    cam = Camera(focus_distance=5.0, f_number=1.8)
    f, n, pitch = cam.focal_length_m, 1.8, cam.pixel_pitch
    for z in (0.5, 2.0, 20.0):
        expected = abs(z - 5.0) * f**2 / (z * (5.0 - f) * n * pitch)
        assert P.circle_of_confusion(z, cam) == pytest.approx(expected)
    assert P.circle_of_confusion(5.0, cam) == 0  # in focus
    far_focus = Camera()  # focus at infinity: the limit f^2 / (Z N p)
    assert P.circle_of_confusion(2.0, far_focus) == pytest.approx(
        far_focus.focal_length_m**2 / (2.0 * 2.0 * far_focus.pixel_pitch)
    )


# --- one drop ---------------------------------------------------------------------------------


def one_drop(x, y, z, diameter, points=64, sigma=0.0):
    plan = D._Slice(z, z, 1, points, max(sigma, 0.3), gaussian=sigma > 0)
    as_row = lambda v: torch.tensor([[v]], dtype=torch.float64)  # noqa: E731
    return {"x": as_row(x), "y": as_row(y), "z": as_row(z), "diameter": as_row(diameter),
            "presence": as_row(1.0), "plan": plan}  # fmt: skip


def splat(drop, depth, exposure=0.004, speed=0.0, wind=0.0, camera=None):
    camera = camera or Camera().scaled_to(*depth.shape[-2:])
    per_drop = {
        "exposure": torch.full((1, 1, 1), exposure, dtype=torch.float64),
        "speed": torch.full((1, 1, 1), speed, dtype=torch.float64),
        "wind": torch.full((1, 1, 1), wind, dtype=torch.float64),
        "rain_rate": torch.tensor([10.0], dtype=torch.float64),
        "min_diameter": 1.0,
    }
    height, width = depth.shape[-2:]
    canvas = torch.zeros(1, height + 2 * D.RING, width + 2 * D.RING, dtype=torch.float64)
    ring = D.RING
    return D._splat_slice(canvas, drop, per_drop, camera, depth)[0, ring:-ring, ring:-ring], camera


def test_one_drop_covers_its_area_and_falls_its_streak_length():
    depth = torch.full((1, 1, 375, 1242), 100.0, dtype=torch.float64)
    z, d, exposure = 2.0, 3.0, 0.004
    streak, camera = splat(one_drop(600.0, 150.0, z, d), depth, exposure)
    width_px = camera.focal * d * 1e-3 / z
    assert float(streak.sum()) == pytest.approx(math.pi / 4 * width_px**2, rel=1e-9)
    rows = torch.nonzero(streak.sum(1) > 0).flatten()
    length = camera.focal * float(P.fall_speed(torch.tensor(d))) * exposure / z
    assert float(rows.max() - rows.min()) == pytest.approx(length, abs=2.0)  # +-1 px each end
    assert float(streak.sum(0).gt(0).sum()) <= 2  # vertical: one or two columns (bilinear)


def test_a_nearer_drop_draws_a_longer_streak_and_a_hidden_one_none():
    depth = torch.full((1, 1, 375, 1242), 100.0, dtype=torch.float64)
    lengths = []
    for z in (1.0, 4.0):
        streak, _ = splat(one_drop(600.0, 150.0, z, 2.0), depth)
        rows = torch.nonzero(streak.sum(1) > 0).flatten()
        lengths.append(int(rows.max() - rows.min()))
    assert lengths[0] > 3 * lengths[1]
    wall = torch.full_like(depth, 1.5)  # the scene is nearer than a drop at 4 m: hidden
    assert float(splat(one_drop(600.0, 150.0, 4.0, 2.0), wall)[0].abs().sum()) == 0
    assert float(splat(one_drop(600.0, 150.0, 1.0, 2.0), wall)[0].sum()) > 0  # in front


def test_wind_slants_the_streak_and_speed_fans_it_out_from_the_centre():
    depth = torch.full((1, 1, 375, 1242), 100.0, dtype=torch.float64)
    streak, _ = splat(one_drop(600.0, 150.0, 1.0, 2.0), depth, wind=5.0)
    cols = torch.nonzero(streak.sum(0) > 0).flatten()
    assert int(cols.max() - cols.min()) > 10  # the wind moved it sideways too
    right, camera = splat(one_drop(1100.0, 180.0, 1.0, 2.0), depth, speed=27.8)
    cx = camera.center()[0]
    cols = torch.nonzero(right.sum(0) > 0).flatten()
    assert float(cols.min()) > cx and int(cols.max() - cols.min()) > 10  # outward, to the right


def test_a_defocused_drop_spreads_the_same_energy_wider():
    depth = torch.full((1, 1, 120, 400), 100.0, dtype=torch.float64)
    sharp, _ = splat(one_drop(200.0, 60.0, 1.0, 2.0, sigma=0.0), depth)
    blurred, _ = splat(one_drop(200.0, 60.0, 1.0, 2.0, sigma=2.0), depth)
    assert float(blurred.sum()) == pytest.approx(float(sharp.sum()), rel=1e-6)
    assert int((blurred > 0).sum()) > 2 * int((sharp > 0).sum())


# --- the drop population ----------------------------------------------------------------------


def test_drop_counts_are_poisson_around_marshall_palmer():
    rate, camera = 10.0, Camera()
    counts, lams = [], []
    for seed in range(40):
        p = replace(sample_physical(1, rain_rate=rate, wind=0.0), seed=torch.tensor([seed]))
        slices = P.sample_drops(p, camera, 375, 1242, far=2.0)  # the same volume for every seed
        counts.append(sum(int((s["presence"] > 0).sum()) for s in slices))
        lams.append(sum(float(s["expected"][0]) for s in slices))
    lam = lams[0]
    volume = sum(float(s["volume"][0]) for s in slices)
    assert lams == [lam] * len(lams)
    assert lam == pytest.approx(P.drop_concentration(rate, 1.0) * volume, rel=1e-6)
    counts = np.array(counts)
    assert abs(counts.mean() - lam) < 4 * math.sqrt(lam / len(counts))  # the mean: lambda
    assert abs(counts.var() / lam - 1) < 0.6  # Poisson: variance = mean (40 draws: loose)


def test_drop_sizes_follow_the_exponential_tail_and_depths_the_frustum():
    p = replace(sample_physical(1, rain_rate=25.0), seed=torch.tensor([7]))
    slices = P.sample_drops(p, Camera(), 375, 1242, far=8.0, min_diameter=1.0)
    last = slices[-1]
    present = last["presence"][0] > 0
    diameters = last["diameter"][0][present].double()
    lam = P.slope(25.0)
    assert float(diameters.mean()) == pytest.approx(1.0 + 1 / lam, rel=0.05)
    assert float(diameters.max()) <= P.MAX_DIAMETER
    z = last["z"][0][present].double()  # uniform in Z^3 over the slice: a frustum
    plan = last["plan"]
    u = (z**3 - plan.near**3) / (plan.far**3 - plan.near**3)
    assert float(u.mean()) == pytest.approx(0.5, abs=0.02)


# --- the whole op -----------------------------------------------------------------------------


def test_photometry_and_attenuation_are_the_written_formulas():
    img, depth = scene()
    depth[:, :, :10] = math.inf  # sky
    p = sample_physical(2, rain_rate=(20.0, 40.0), visibility=300.0, airlight=0.7)
    layers = physical_rain(img, depth, p, return_layers=True)
    cam = Camera().scaled_to(40, 120)
    (cx, cy), f = cam.center(), cam.focal
    rows, cols = torch.arange(40.0).view(-1, 1), torch.arange(120.0).view(1, -1)
    along_ray = torch.sqrt(1 + ((rows - cy) / f) ** 2 + ((cols - cx) / f) ** 2)
    beta = (0.312e-3 * p.rain_rate**0.67 + -math.log(0.05) / 300.0).view(-1, 1, 1, 1)
    t = torch.exp(-beta * depth * along_ray)
    t[:, :, :10] = 1.0  # the sky is its own airlight
    assert torch.allclose(layers["transmission"], t, atol=1e-6)
    # the airlight: the sky's pixels weighted towards the horizon row, times `airlight`
    horizon = math.ceil(cy)
    weight = torch.exp((rows - horizon) / (0.15 * 40)).clamp(max=1)[:10]
    sky = (img[..., :10, :] * weight).sum(dim=(2, 3), keepdim=True) / (weight.sum() * 120)
    hazed = img * t + 0.7 * sky * (1 - t)
    assert torch.allclose(layers["attenuated"], hazed, atol=1e-6)
    # a drop: 0.94 x its field of view (half the sky, half the scene below) + 0.06 ambient
    below = img[..., horizon:, :].mean(dim=(2, 3), keepdim=True)
    view = 0.94 * (sky + below) / 2 + 0.06 * img.mean(dim=(2, 3), keepdim=True)
    light = p.drop_gain.view(-1, 1, 1, 1) * view  # no lamp: nothing 4x brighter than the mean
    alpha = 1 - (1 - layers["streaks"]) * torch.exp(-layers["grain"])  # drops, far grain
    assert torch.allclose(layers["coverage"], alpha, atol=1e-6)
    expected = ((1 - alpha) * hazed + alpha * light).clamp(0, 1)
    assert torch.allclose(layers["output"], expected, atol=1e-6)


def test_more_rain_more_streaks_and_short_exposures_are_sharper():
    img, depth = scene(1, 80, 240)
    base = sample_physical(1, rain_rate=5.0, exposure=0.004, wind=0.0)
    coverage = {}
    for rate in (5.0, 50.0):
        for exposure in (0.001, 0.016):
            p = replace(base, rain_rate=torch.tensor([rate]), exposure=torch.tensor([exposure]))
            coverage[rate, exposure] = physical_rain(img, depth, p, return_layers=True)["streaks"]
    assert coverage[50.0, 0.004 * 4].sum() > 3 * coverage[5.0, 0.016].sum()
    assert coverage[50.0, 0.001].max() > 2 * coverage[50.0, 0.016].max()  # Garg & Nayar


def test_a_near_wall_hides_the_rain_behind_it():
    img, depth = scene(1, 80, 240, metres=50.0)
    p = sample_physical(1, rain_rate=50.0)
    open_road = physical_rain(img, depth, p, return_layers=True)["streaks"]
    near_wall = physical_rain(img, torch.full_like(depth, 0.4), p, return_layers=True)
    wall = physical_rain(img, torch.full_like(depth, 0.09), p, return_layers=True)
    assert 0 < float(near_wall["streaks"].sum()) < float(open_road.sum())  # 0.1-0.4 m: in front
    assert float(near_wall["grain"].abs().sum()) == 0  # the grain starts at `far`
    assert float(wall["coverage"].abs().sum()) == 0  # the nearest drops fall at 0.1 m


def test_the_augmentation_replays_and_p_zero_is_identity():
    img, depth = scene()
    aug = PhysicalRainAug(rain_rate=(10, 50), speed_kmh=(0, 100))
    first = aug(img, depth=depth)
    assert torch.equal(first, aug(img, params=aug.last_params.to_dict(), depth=depth))
    assert not torch.equal(first, aug(img, depth=depth))  # a new draw
    assert torch.equal(PhysicalRainAug(p=0.0)(img, depth=depth), img)
    torch.manual_seed(0)
    some = PhysicalRainAug(p=0.5, far=1.5)(img.repeat(4, 1, 1, 1), depth=depth.repeat(4, 1, 1, 1))
    kept = [torch.equal(a, b) for a, b in zip(some, img.repeat(4, 1, 1, 1), strict=True)]
    assert 0 < sum(kept) < len(kept)  # p = 0.5: some rained, some left alone
    assert PhysicalRainAug(rain_rate="violent").ranges["rain_rate"] == (50.0, 100.0)
    same = PhysicalRainAug(same_on_batch=True)
    same(img, depth=depth)
    assert same.last_params.rain_rate[0] == same.last_params.rain_rate[1]


def test_the_augmentation_reads_nothing_on_the_host():
    img, depth = scene()
    aug = PhysicalRainAug(rain_rate="heavy", far=1.5, validate=False)
    aug(img, depth=depth)
    with HostSyncCounter() as counter:
        aug(img, depth=depth)
    assert counter.where == []


def test_gradients_reach_the_image_and_every_continuous_parameter():
    img, depth = scene(1, 6, 10, dtype=torch.float64)
    img = img[:, :1]
    drawn = sample_physical(1, rain_rate=8.0, speed_kmh=30.0, visibility=200.0)
    names = ("rain_rate", "exposure", "wind", "speed_kmh", "drop_gain", "airlight", "visibility")
    camera = Camera(focal=20.0, principal_point=None, image_size=(6, 10))
    kwargs = {"near": 0.5, "far": 1.5, "slices": 2, "min_diameter": 1.5}
    bounds = {"rain_rate": 8.0, "exposure": 0.006, "wind": 3.0, "speed_kmh": 30.0}

    def rain(x, *values):
        p = replace(drawn, **dict(zip(names, values, strict=True)))
        return physical_rain(x, depth, p, camera, bounds=bounds, **kwargs)

    inputs = [img.requires_grad_()] + [getattr(drawn, n).double().requires_grad_() for n in names]
    assert torch.autograd.gradcheck(rain, inputs, eps=1e-6, atol=1e-5)
    rain(*inputs).square().sum().backward()  # and none of them is trivially zero
    assert all(float(x.grad.abs().sum()) > 0 for x in inputs)


@pytest.mark.parametrize("dtype", [torch.float16, torch.bfloat16, torch.float32, torch.float64])
def test_float_dtypes_tiny_images_and_autocast(dtype):
    img, depth = scene(1, 4, 6, dtype=dtype)
    p = sample_physical(1, rain_rate=20.0)
    out = physical_rain(img, depth, p)
    assert out.dtype == dtype and out.shape == img.shape and bool(out.isfinite().all())
    with torch.autocast("cpu", dtype=torch.bfloat16):
        assert PhysicalRainAug()(img, depth=depth).dtype == dtype


def test_camera_from_kitti_calib_and_scaling(tmp_path):
    calib = tmp_path / "calib_cam_to_cam.txt"
    calib.write_text(
        "calib_time: 09-Jan-2012 13:57:47\nS_rect_02: 1.242000e+03 3.750000e+02\n"
        "P_rect_02: 7.215377e+02 0 6.095593e+02 4.485728e+01 0 7.215377e+02 1.728540e+02 "
        "2.163791e-01 0 0 1 2.745884e-03\n"
    )
    cam = Camera.from_kitti_calib(calib, exposure=0.002)
    assert (cam.focal, cam.principal_point, cam.image_size) == (
        721.5377, (609.5593, 172.854), (375, 1242)
    )  # fmt: skip
    assert cam.exposure == 0.002
    half = cam.scaled_to(187, 621)
    assert half.focal == pytest.approx(cam.focal / 2)
    assert P.circle_of_confusion(2.0, half) == pytest.approx(P.circle_of_confusion(2.0, cam) / 2)
    with pytest.raises(ValueError, match="P_rect_03"):
        Camera.from_kitti_calib(calib, camera=3)
    with pytest.raises(ValueError, match="P_rect_03"):
        Camera.kitti_baseline(calib)
    # the 2011_09_26 drives' right colour camera: tx = -f b, so b = (44.857 + 339.52) / f
    calib.write_text(calib.read_text() + "P_rect_03: 7.215377e+02 0 6.095593e+02 -3.395242e+02 "
                     "0 7.215377e+02 1.728540e+02 2.199936e+00 0 0 1 2.729905e-03\n")  # fmt: skip
    assert Camera.kitti_baseline(calib) == pytest.approx((44.85728 + 339.5242) / 721.5377)


# --- bad input --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rain_rate": -1.0}, "rain_rate"),
        ({"rain_rate": float("nan")}, "rain_rate"),
        ({"rain_rate": "drizzle"}, "rain_rate"),
        ({"rain_rate": 10.0, "speed_kmh": -5.0}, "speed_kmh"),
        ({"rain_rate": 10.0, "airlight": 4.0}, "airlight"),
        ({"rain_rate": 10.0, "wetness": 1.5}, "wetness"),
        ({"rain_rate": 10.0, "puddles": float("nan")}, "puddles"),
        ({"rain_rate": 10.0, "visibility": 0.0}, "visibility"),
    ],
)
def test_bad_ranges_name_the_argument(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        sample_physical(2, **kwargs)
    with pytest.raises((ValueError, TypeError), match=match):
        PhysicalRainAug(**kwargs)


def test_bad_params_depth_and_camera_name_the_argument():
    img, depth = scene()
    p = sample_physical(2, rain_rate=10.0)
    with pytest.raises(ValueError, match=r"params\.rain_rate"):
        physical_rain(img, depth, replace(p, rain_rate=torch.tensor([10.0, -1.0])))
    for bad, match in [(float("nan"), "NaN"), (-2.0, "> 0"), (0.0, "sparse")]:
        broken = depth.clone()
        broken[0, 0, 3, 3] = bad
        with pytest.raises(ValueError, match=match):
            physical_rain(img, broken, p)
    with pytest.raises(ValueError, match="depth: expected shape"):
        physical_rain(img, depth[..., :-1], p)
    with pytest.raises(TypeError, match="depth"):
        physical_rain(img, depth.numpy(), p)
    with pytest.warns(UserWarning, match="millimetres"):
        physical_rain(img, depth * 1000, p)
    with pytest.raises(ValueError, match="focal"):
        Camera(focal=0.0)
    with pytest.raises(ValueError, match=r"depth: PhysicalRainAug needs"):
        PhysicalRainAug()(img)


@pytest.mark.slow
def test_physical_rain_compiles_fullgraph_once_for_every_draw():
    from functools import partial

    from torch._dynamo.testing import CompileCounterWithBackend

    torch._dynamo.reset()
    counter = CompileCounterWithBackend("inductor")
    bounds = {"rain_rate": 50.0, "exposure": 0.005, "wind": 3.0, "speed_kmh": 0.0}
    kwargs = {"bounds": bounds, "far": 1.0, "slices": 2, "validate": False}
    compiled = torch.compile(
        partial(physical_rain, **kwargs), backend=counter, fullgraph=True, dynamic=False
    )
    img, depth = scene(2, 24, 64)
    for seed in (0, 1):  # another draw, the same static sizes: the same graph
        p = sample_physical(2, rain_rate=(10, 50), generator=torch.Generator().manual_seed(seed))
        expected = physical_rain(img, depth, p, **kwargs)
        torch.testing.assert_close(compiled(img, depth, p), expected, atol=1e-5, rtol=0)
    assert counter.frame_count == 1


# --- light from the image ---------------------------------------------------------------------


def _street(sky_level: float):
    """A 40x120 scene: sky above row 10 at ``sky_level``, a grey street below at 20 m."""
    img, depth = torch.full((1, 3, 40, 120), 0.3), torch.full((1, 1, 40, 120), 20.0)
    img[..., :10, :], depth[..., :10, :] = sky_level, math.inf
    return img, depth


@pytest.mark.parametrize("rate", [1.0, 25.0])
def test_a_night_sky_stays_dark_and_a_bright_sky_stays_bright(rate):
    for level in (0.02, 0.95):
        img, depth = _street(level)
        img[..., 10:, :] = level / 3  # at night the street is dark too
        p = sample_physical(1, rain_rate=rate, airlight=1.0)
        out = physical_rain(img, depth, p, return_layers=True)
        sky = out["attenuated"][..., :10, :]
        assert torch.allclose(sky, img[..., :10, :], atol=1e-6)  # the veil leaves the sky be
        moved = (out["output"][..., :10, :] - img[..., :10, :]).abs().mean()
        assert float(moved) < (0.002 if rate == 1.0 else 0.02)  # drops only, a few in sky
        street = out["attenuated"][..., 10:, :]
        assert float(street.max()) <= max(level, level / 3) + 1e-6  # veiled towards the sky


def test_a_lamp_lights_the_rain_around_it_at_night():
    img, depth = torch.full((1, 3, 80, 240), 0.01), torch.full((1, 1, 80, 240), 30.0)
    lit = img.clone()
    lit[..., 30:38, 116:124] = 1.0  # a street lamp
    p = sample_physical(1, rain_rate=50.0, drop_gain=1.0, airlight=1.0)
    dark, lamp = physical_rain(img, depth, p), physical_rain(lit, depth, p)
    halo = (lamp - dark)[..., 20:50, 100:140].clone()
    halo[..., 10:18, 16:24] = 0  # the lamp itself
    assert float(halo.max()) > 0.02  # the veil and the drops glow around it
    assert float((lamp - dark)[..., :, :40].abs().max()) < 2e-3  # a lamp lights its own place
