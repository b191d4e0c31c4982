"""pixel_filter against an explicit per-pixel loop, unfold == shift, gradients, bad input."""

import pytest
import torch
import torch.nn.functional as F

from kpn import pixel_filter, pixel_filter_dilations


def loop_reference(x, kernels, dilation):
    """out[b, c, p] = sum_k kernels[b, c*K*K + k (or k), p] * x[b, c, p + d * offset_k]."""
    batch, channels, height, width = x.shape
    taps = kernels.shape[1]
    shared = (
        taps != channels * (taps // channels)
        or int((taps // channels) ** 0.5) ** 2 != taps // channels
    )
    size = round((taps if shared else taps // channels) ** 0.5)
    out = torch.zeros_like(x)
    for b in range(batch):
        for c in range(channels):
            for r in range(height):
                for q in range(width):
                    total = 0.0
                    for i in range(size):
                        for j in range(size):
                            rr, qq = r + dilation * (i - size // 2), q + dilation * (j - size // 2)
                            if 0 <= rr < height and 0 <= qq < width:
                                k = i * size + j if shared else c * size * size + i * size + j
                                total += float(kernels[b, k, r, q]) * float(x[b, c, rr, qq])
                    out[b, c, r, q] = total
    return out


@pytest.mark.parametrize("impl", ["unfold", "shift", "conv"])
@pytest.mark.parametrize("dilation", [1, 2, 3, 4])
@pytest.mark.parametrize(("size", "shared"), [(3, False), (3, True), (5, False)])
def test_matches_the_loop(impl, dilation, size, shared):
    g = torch.Generator().manual_seed(dilation)
    x = torch.rand(2, 3, 6, 7, generator=g, dtype=torch.float64)
    kernels = torch.randn(
        2, (1 if shared else 3) * size * size, 6, 7, generator=g, dtype=torch.float64
    )
    torch.testing.assert_close(
        pixel_filter(x, kernels, dilation, impl), loop_reference(x, kernels, dilation)
    )


def test_single_channel_images():
    x, kernels = (
        torch.rand(1, 1, 5, 5, dtype=torch.float64),
        torch.rand(1, 9, 5, 5, dtype=torch.float64),
    )
    torch.testing.assert_close(pixel_filter(x, kernels, 2), loop_reference(x, kernels, 2))


@pytest.mark.parametrize("shared", [False, True])
def test_unfold_equals_shift(device, shared):
    x = torch.rand(2, 3, 33, 47, device=device)
    kernels = torch.randn(2, 9 if shared else 27, 33, 47, device=device)
    for dilation in (1, 2, 3, 4):
        a = pixel_filter(x, kernels, dilation, "unfold")
        b = pixel_filter(x, kernels, dilation, "shift")
        torch.testing.assert_close(a, b, atol=1e-6, rtol=1e-6)


@pytest.mark.parametrize("impl", ["unfold", "shift", "conv"])
@pytest.mark.parametrize("shared", [False, True])
def test_gradcheck(impl, shared):
    x = torch.rand(1, 3, 5, 6, dtype=torch.float64, requires_grad=True)
    kernels = torch.randn(1, 9 if shared else 27, 5, 6, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, k: pixel_filter(a, k, 2, impl), (x, kernels))


@pytest.mark.parametrize("shared", [False, True])
def test_fused_dilations_gradcheck(shared):
    x = torch.rand(1, 3, 6, 7, dtype=torch.float64, requires_grad=True)
    kernels = torch.randn(1, 9 if shared else 27, 6, 7, dtype=torch.float64, requires_grad=True)
    fused = lambda a, k: pixel_filter_dilations(a, k, (1, 2, 4), "shift")  # noqa: E731
    assert torch.autograd.gradcheck(fused, (x, kernels))


def test_shift_and_conv_gradients_equal_unfold_gradients():
    x = torch.rand(2, 3, 9, 10, requires_grad=True)
    kernels = torch.randn(2, 27, 9, 10, requires_grad=True)
    grads = []
    for impl in ("unfold", "shift", "conv"):
        out = pixel_filter_dilations(x, kernels, impl=impl)
        grads.append(
            torch.autograd.grad(
                (out * torch.linspace(0, 1, out.numel()).view_as(out)).sum(), (x, kernels)
            )
        )
    for other in grads[1:]:
        for a, b in zip(grads[0], other, strict=True):
            torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("dtype", [torch.float16, torch.bfloat16])
@pytest.mark.parametrize("impl", ["unfold", "shift", "conv"])
def test_half_precision(dtype, impl):
    x, kernels = torch.rand(1, 3, 8, 9), torch.rand(1, 27, 8, 9) / 9
    out = pixel_filter(x.to(dtype), kernels.to(dtype), 2, impl)
    assert out.dtype == dtype
    torch.testing.assert_close(out.float(), pixel_filter(x, kernels, 2), atol=2e-2, rtol=2e-2)


def test_dilation_stack_order():
    x, kernels = torch.rand(1, 3, 8, 8), torch.rand(1, 27, 8, 8)
    stack = pixel_filter_dilations(x, kernels, (1, 3))
    torch.testing.assert_close(stack[:, 3:], pixel_filter(x, kernels, 3))


@pytest.mark.parametrize(
    ("x", "kernels", "kwargs", "error", "match"),
    [
        (torch.rand(1, 3, 4, 4), torch.rand(1, 10, 4, 4), {}, ValueError, "K\\*K or C\\*K\\*K"),
        (torch.rand(1, 3, 4, 4), torch.rand(1, 12, 4, 4), {}, ValueError, "odd"),
        (torch.rand(1, 3, 4, 4), torch.rand(1, 27, 4, 5), {}, ValueError, "size"),
        (torch.rand(1, 3, 4, 4), torch.rand(2, 27, 4, 4), {}, ValueError, "batch"),
        (torch.rand(1, 3, 4, 4), torch.rand(1, 27, 4, 4), {"dilation": 0}, ValueError, "dilation"),
        (torch.ones(1, 3, 4, 4, dtype=torch.int64), torch.rand(1, 27, 4, 4), {}, TypeError, "x"),
        (torch.rand(3, 4, 4), torch.rand(1, 27, 4, 4), {}, TypeError, "x"),
        (torch.rand(1, 3, 4, 4), torch.rand(1, 27, 4, 4), {"impl": "cuda"}, ValueError, "impl"),
    ],
)
def test_bad_input(x, kernels, kwargs, error, match):
    with pytest.raises(error, match=match):
        pixel_filter(x, kernels, **kwargs)


def test_bad_dilations():
    with pytest.raises(ValueError, match="dilations"):
        pixel_filter_dilations(torch.rand(1, 3, 4, 4), torch.rand(1, 27, 4, 4), (1, 0))


@pytest.mark.parametrize("shared", [False, True])
def test_fused_sums_equal_the_in_place_ones(shared):
    """The formulation traced under torch.compile, run eagerly against the eager one."""
    from kpn import functional as f

    torch.manual_seed(0)
    dilations, size, pad = (1, 2, 3), 3, 3
    x = torch.rand(2, 3, 9, 11, dtype=torch.float64)
    weights = torch.randn(2, 1 if shared else 3, 9, 9, 11, dtype=torch.float64)
    grad_out = torch.randn(2, 3, 3, 9, 11, dtype=torch.float64)
    padded = F.pad(x, (pad,) * 4)
    reference = pixel_filter_dilations(x, weights.flatten(1, 2), dilations, "unfold")
    torch.testing.assert_close(f._fused_forward(padded, weights, size, dilations), reference)
    for fused, in_place, args in (
        (f._fused_backward_x, f._inplace_backward_x, (grad_out, weights, size, dilations, pad)),
        (f._fused_backward_w, f._inplace_backward_w, (grad_out, padded, weights, size, dilations)),
    ):
        torch.testing.assert_close(fused(*args), in_place(*args))


@pytest.mark.parametrize("shared", [False, True])
def test_shift_path_compiles_fullgraph_forward_and_backward(shared):
    # torch.compile traces the hand-written backward too (about 25 s per case on 2 cores);
    # static shapes, as in a training loop with a fixed crop
    torch._dynamo.reset()
    torch.manual_seed(0)
    x = torch.rand(1, 3, 24, 32, requires_grad=True)
    kernels = torch.randn(1, 9 if shared else 27, 24, 32, requires_grad=True)

    def run(x, kernels):
        return pixel_filter_dilations(x, kernels, (1, 2, 3, 4), "shift")

    compiled = torch.compile(run, fullgraph=True, dynamic=False)
    weight = torch.randn(1, 12, 24, 32)
    out = compiled(x, kernels)
    torch.testing.assert_close(out, run(x, kernels), rtol=1e-4, atol=1e-5)
    (out * weight).sum().backward()
    traced = (x.grad.clone(), kernels.grad.clone())
    x.grad = kernels.grad = None
    (run(x, kernels) * weight).sum().backward()
    torch.testing.assert_close(traced[0], x.grad, rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(traced[1], kernels.grad, rtol=1e-4, atol=1e-5)


def test_auto_picks_conv_only_while_exporting_to_onnx(monkeypatch):
    from kpn import functional as filtering

    assert filtering._resolve("auto") == "shift"
    monkeypatch.setattr(torch.onnx, "is_in_onnx_export", lambda: True)
    assert filtering._resolve("auto") == "conv"
    assert filtering._resolve("shift") == "shift"  # an explicit choice is kept


def test_zero_pad_op_is_a_registered_pure_op_equal_to_f_pad():
    """The opaque padding that the compiled path uses (so inductor cannot inline it as masks)."""
    from kpn import functional as filtering

    if filtering._zero_pad is None:
        pytest.skip("torch.library.custom_op needs torch >= 2.4")
    x = torch.rand(2, 3, 5, 7, dtype=torch.float64)
    for image in (x, x.to(memory_format=torch.channels_last)):  # contiguous out, either way
        torch.library.opcheck(filtering._zero_pad, (image, 2))
        padded = torch.ops.kpn.zero_pad(image, 2)
        torch.testing.assert_close(padded, F.pad(x, (2, 2, 2, 2)))
        assert padded.is_contiguous()


def test_shift_path_survives_torch_export():
    """torch.export traces the compile branch: the exported program carries kpn::zero_pad."""

    class Filter(torch.nn.Module):
        def forward(self, x, kernels):
            return pixel_filter_dilations(x, kernels, (1, 2), "shift")

    x, kernels = torch.rand(1, 3, 12, 16), torch.randn(1, 27, 12, 16)
    program = torch.export.export(Filter(), (x, kernels))
    torch.testing.assert_close(program.module()(x, kernels), Filter()(x, kernels))
