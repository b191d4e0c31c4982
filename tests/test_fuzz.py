"""Property fuzzing: any shape, dtype, range or parameter either works or raises a named error.

"Works" is finite output of the right shape and dtype; "a named error" is a ValueError or
TypeError whose message starts with the argument at fault. Anything else (an IndexError deep in
torch, a NaN, a wrong shape) fails. Few examples by default, more with ``--slow``.
"""

import math

import pytest
import torch

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import kpn  # noqa: E402
from depth import eigen_metrics  # noqa: E402
from kpn.functional import pixel_filter  # noqa: E402
from kpn.metrics import psnr, ssim  # noqa: E402
from rainaug import RCFLaneAug, preset_names, sample_preset  # noqa: E402
from rainaug.functional import rcflane  # noqa: E402

NAMED = (ValueError, TypeError)
FLOATS = st.sampled_from([torch.float32, torch.float64, torch.float16, torch.bfloat16])
sizes = st.integers(min_value=0, max_value=40)


def named(error: Exception) -> bool:
    """The message names an argument: ``name: ...`` (or ``pretrained: ...``)."""
    head = str(error).split(":")[0].strip()
    return bool(head) and " " not in head.strip("`'\"")


def works_or_names(run, check):
    try:
        out = run()
    except NAMED as error:
        assert named(error), f"unnamed error: {error!r}"
        return
    check(out)


@settings(deadline=None)
@given(
    batch=st.integers(0, 3),
    channels=st.sampled_from([1, 2, 3, 4]),
    height=sizes,
    width=sizes,
    dtype=FLOATS,
    preset=st.sampled_from(preset_names()),
    scale=st.one_of(st.floats(0, 2), st.sampled_from([255.0, math.inf, math.nan])),
)
def test_rcflane_on_any_image(batch, channels, height, width, dtype, preset, scale):
    image = (torch.rand(batch, channels, height, width) * scale).to(dtype)

    def run():
        params = sample_preset(preset, batch, max(height, 1), max(width, 1))
        return rcflane(image, params)

    def check(out):
        assert out.shape == image.shape and out.dtype == image.dtype
        assert bool(torch.isfinite(out.float()).all()) and bool((out >= 0).all())

    works_or_names(run, check)


@settings(deadline=None)
@given(
    density=st.one_of(st.floats(-1, 2), st.tuples(st.floats(0, 1), st.floats(0, 1))),
    length=st.one_of(st.integers(-5, 150), st.tuples(st.integers(1, 99), st.integers(1, 99))),
    width=st.integers(-2, 120),
    opacity=st.floats(0, 60),
    reference_width=st.one_of(st.none(), st.floats(1e-3, 5000)),
)
def test_rcflane_aug_with_any_ranges(density, length, width, opacity, reference_width):
    def run():
        aug = RCFLaneAug(density=density, length=length, width=width, opacity=opacity,
                         reference_width=reference_width)  # fmt: skip
        return aug(torch.rand(2, 3, 24, 32))

    works_or_names(run, lambda out: out.shape == (2, 3, 24, 32) and torch.isfinite(out).all())


@settings(deadline=None)
@given(
    batch=st.integers(0, 2),
    height=sizes,
    width=sizes,
    kernel=st.sampled_from([1, 2, 3, 5]),
    dilation=st.integers(0, 4),
)
def test_pixel_filter_on_any_shape(batch, height, width, kernel, dilation):
    image = torch.rand(batch, 3, height, width)
    kernels = torch.rand(batch, 3 * kernel * kernel, height, width)

    def check(out):
        assert out.shape == image.shape and bool(torch.isfinite(out).all())

    works_or_names(lambda: pixel_filter(image, kernels, kernel, dilation), check)


@settings(deadline=None)
@given(height=st.integers(1, 40), width=st.integers(1, 40), channel=st.sampled_from(["rgb", "y"]))
def test_psnr_and_ssim_on_any_size(height, width, channel):
    pred, target = torch.rand(2, 3, height, width), torch.rand(2, 3, height, width)

    def run():
        return psnr(pred, target, channel=channel), ssim(pred, target, channel=channel)

    works_or_names(run, lambda out: all(math.isfinite(float(v)) for v in out))


@settings(deadline=None)
@given(
    missing=st.floats(0, 1),
    nan_predictions=st.booleans(),
    height=st.integers(1, 16),
    scale=st.floats(0, 200),
)
def test_eigen_metrics_on_any_depth(missing, nan_predictions, height, scale):
    gt = torch.rand(2, 1, height, 20) * scale
    gt[torch.rand_like(gt) < missing] = 0.0
    pred = torch.rand_like(gt) * 80
    if nan_predictions:
        pred[0, 0, 0, 0] = float("nan")

    def check(out):
        numbers = [v for k, v in out.items() if not k.startswith("n_")]
        assert all(math.isfinite(v) for v in numbers)

    works_or_names(lambda: eigen_metrics(pred, gt), check)


@pytest.fixture(scope="module")
def restorer():
    return kpn.create_model("kpn_t", pretrained=True)


@settings(deadline=None, max_examples=10)
@given(height=st.integers(1, 48), width=st.integers(1, 48), dtype=FLOATS)
def test_restore_on_any_size_and_dtype(restorer, height, width, dtype):
    from kpn.inference import restore

    image = torch.rand(1, 3, height, width).to(dtype)

    def check(out):
        assert out.shape == image.shape and out.dtype == dtype
        assert bool(torch.isfinite(out.float()).all())

    works_or_names(lambda: restore(restorer, image), check)


@settings(deadline=None)
@given(
    batch=st.integers(0, 2),
    height=st.integers(0, 24),
    width=st.integers(0, 24),
    dtype=FLOATS,
    rain_rate=st.one_of(st.floats(0.1, 150), st.sampled_from([0.0, -1.0, math.nan, math.inf])),
    metres=st.one_of(st.floats(0.2, 500), st.sampled_from([0.0, -1.0, math.nan, math.inf])),
)
def test_physical_rain_on_any_image_and_rate(batch, height, width, dtype, rain_rate, metres):
    from rainaug import PhysicalRainAug

    def run():
        aug = PhysicalRainAug(rain_rate=rain_rate, far=1.5)
        depth = torch.full((batch, 1, height, width), metres, dtype=dtype)
        return aug(torch.rand(batch, 3, height, width).to(dtype), depth=depth)

    def check(out):
        assert out.shape == (batch, 3, height, width) and out.dtype == dtype
        assert bool(torch.isfinite(out).all())

    works_or_names(run, check)


@pytest.mark.parametrize("dtype", [torch.float16, torch.bfloat16, torch.float32, torch.float64])
@pytest.mark.parametrize("autocast", [None, torch.bfloat16, torch.float16])
def test_the_augmentations_take_every_float_dtype_in_and_out_of_cpu_autocast(dtype, autocast):
    """kornia's own augmentations pass these; so must ours (float16 in autocast broke the check)."""
    from rainaug import PhysicalRainAug

    x, depth = torch.rand(2, 3, 24, 40).to(dtype), torch.full((2, 1, 24, 40), 9.0)
    with torch.autocast("cpu", dtype=autocast or torch.bfloat16, enabled=autocast is not None):
        for out in (RCFLaneAug.from_preset("heavy")(x), PhysicalRainAug(far=1.5)(x, depth=depth)):
            assert out.dtype == dtype and bool(torch.isfinite(out).all())


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda aug: aug(torch.rand(1, 1, 3, 8, 8)), "input: expected shape"),
        (lambda aug: aug(torch.rand(1, 3, 8, 8, device="meta")), "input: a meta tensor"),
        (lambda aug: aug(torch.rand(1, 3, 8, 8), depth=[[1.0]]), "depth: expected"),
        (lambda aug: aug(torch.zeros(1, 3, 8, 8, dtype=torch.uint8)), "input: expected a float"),
    ],
)
def test_augmentation_input_of_the_wrong_kind_is_a_named_error(call, match):
    from rainaug import PhysicalRainAug

    for aug in (RCFLaneAug.from_preset("light"), PhysicalRainAug()):
        with pytest.raises((ValueError, TypeError), match=match):
            call(aug)


def test_parameters_for_an_empty_image_are_refused():
    for height, width in ((0, 10), (10, 0)):
        with pytest.raises(ValueError, match=r"height|width"):
            sample_preset("heavy", 2, height, width)
        with pytest.raises(ValueError, match=r"height|width"):
            sample_preset("mixed", 2, height, width)
