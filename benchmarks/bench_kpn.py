"""Per-pixel filtering and restorer speed, from one run.

    python benchmarks/bench_kpn.py [--device cuda] [--repeats 3] [--skip-models] [--only-training]
    python benchmarks/bench_kpn.py --only-models [--models prn_r drsformer_t ...]
    python benchmarks/bench_kpn.py --only-deploy   # needs the [export] extra
    python benchmarks/bench_kpn.py --only-roofline  # the filter vs its memory roofline
    python benchmarks/bench_kpn.py --only-layout    # CPU inference, NCHW vs channels-last convs

1. ms per training step (batch 4 x 96x320) of the restorer ablation's variants, in float32,
   bf16 autocast and channels-last: the basis of the ablation's equal-wall-clock comparison.
2. ``pixel_filter_dilations`` "unfold" vs "shift" vs "conv" at 1238x374, C=3, K=3, dilations
   1-4 (the KPN's call), B=1 and B=4: forward, and forward + backward with gradients for image
   and kernels (DLKPN's layer 2) or kernels only (layer 1: the image is the input); time, and
   the memory autograd keeps for backward (saved tensors, counted exactly).
3. parameters and ms per 1238x374 image (inference) of every registered restorer (the KPNs,
   the PReNet family, DRSformer), and the DLKPN / KPN ratios (target <= 1.3).
4. (``--only-roofline``) the filter at B=1, eager and under ``torch.compile(fullgraph=True)``,
   forward and forward + backward, against the time its minimum memory traffic takes at the
   measured copy bandwidth.
5. (``--only-layout``) ms per 1238x374 image with the convs the models run channels-last on
   the CPU (``kpn.models.blocks.channels_last_on_cpu``) against the same models kept in NCHW,
   interleaved: the speed-up of the layout, and the DLKPN / KPN ratio either way.
6. deployment: eager torch vs ONNX Runtime (CPU, the same number of threads) per 1238x374
   image, and a 3000x4000 photo restored whole vs in 512-px tiles (overlap 32): time and the
   process's peak resident memory (each case in a fresh process, so peaks do not mix).
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import resource
import tempfile
import time
from contextlib import ExitStack
from unittest import mock

import torch
from benchmarks_common import best_ms

import kpn
from kpn import pixel_filter_dilations
from kpn.engine import Precision, fused_optimizer_options, prepare_model
from kpn.evaluation.timing import ms_per_image
from kpn.training.trainer import forward_stages

HEIGHT, WIDTH = 374, 1238
DILATIONS = (1, 2, 3, 4)


def saved_bytes(run) -> int:
    """Bytes autograd saves for backward while ``run`` builds its graph (shared storages once)."""
    storages: dict[int, int] = {}

    def pack(tensor):
        storage = tensor.untyped_storage()
        storages[storage.data_ptr()] = storage.nbytes()
        return tensor

    with torch.autograd.graph.saved_tensors_hooks(pack, lambda t: t):
        out = run()
    del out
    return sum(storages.values())


def filtering(batch: int, repeats: int, device: str, image_grad: bool) -> None:
    x = torch.rand(batch, 3, HEIGHT, WIDTH, device=device, requires_grad=image_grad)
    kernels = torch.randn(batch, 27, HEIGHT, WIDTH, device=device, requires_grad=True)
    weight = torch.randn(batch, 3 * len(DILATIONS), HEIGHT, WIDTH, device=device)
    rows = {}
    for impl in ("unfold", "shift", "conv"):

        def forward(impl=impl):  # the KPN's call: the same kernels at the four dilations
            return pixel_filter_dilations(x, kernels, DILATIONS, impl)

        def forward_backward():
            (forward() * weight).sum().backward()

        with torch.no_grad():
            fwd = best_ms(forward, repeats, device)
        rows[impl] = (fwd, best_ms(forward_backward, repeats, device), saved_bytes(forward) / 2**20)
    grads = "image and kernels (DLKPN layer 2)" if image_grad else "kernels only (KPN layer 1)"
    print(
        f"pixel_filter_dilations B={batch} C=3 K=3 dilations 1-4, {WIDTH}x{HEIGHT}, {device}; "
        f"gradients: {grads}"
    )
    print(f"{'impl':<8}{'fwd ms':>10}{'fwd+bwd ms':>12}{'saved MB':>10}")
    for impl, (fwd, both, mb) in rows.items():
        print(f"{impl:<8}{fwd:>10.1f}{both:>12.1f}{mb:>10.0f}")
    (uf, ub, um), (sf, sb, sm) = rows["unfold"], rows["shift"]
    print(
        f"shift speed-up: fwd {uf / sf:.1f}x, fwd+bwd {ub / sb:.1f}x; "
        f"saved memory {sm / um:.2f} of unfold\n"
    )


def copy_bandwidth(repeats: int, device: str) -> float:
    """Bytes per second of a 50 MB copy into a preallocated buffer (read + write)."""
    source = torch.rand(13_000_000, device=device)
    target = torch.empty_like(source)
    ms = best_ms(lambda: target.copy_(source), repeats, device)
    return 2 * source.nbytes / (ms / 1e3)


def roofline(repeats: int, device: str) -> None:
    """``pixel_filter_dilations`` eager and compiled against the time its minimum traffic takes.

    Minimum traffic, float32: forward reads the image and kernels and writes the output once;
    backward reads the output gradient, image and kernels and writes both gradients once.
    """
    x = torch.rand(1, 3, HEIGHT, WIDTH, device=device, requires_grad=True)
    kernels = torch.randn(1, 27, HEIGHT, WIDTH, device=device, requires_grad=True)
    weight = torch.randn(1, 3 * len(DILATIONS), HEIGHT, WIDTH, device=device)
    image, taps, out = x.nbytes, kernels.nbytes, weight.nbytes
    traffic = {"fwd": image + taps + out, "fwd+bwd": 2 * (image + taps + out) + image + taps}
    bandwidth = copy_bandwidth(repeats, device)
    eager = lambda a, b: pixel_filter_dilations(a, b, DILATIONS)  # noqa: E731
    compiled = torch.compile(eager, fullgraph=True, dynamic=False)
    print(f"pixel_filter_dilations B=1 C=3 K=3 dilations 1-4, {WIDTH}x{HEIGHT}, {device}")
    print(f"host allocator: {_allocator()}")
    print(
        f"copy bandwidth {bandwidth / 1e9:.1f} GB/s; minimum traffic "
        f"fwd {traffic['fwd'] / 1e6:.0f} MB, fwd+bwd {traffic['fwd+bwd'] / 1e6:.0f} MB"
    )
    print(f"{'':<10}{'roofline ms':>12}{'eager ms':>10}{'compiled ms':>12}{'compiled / roof':>16}")
    for name in ("fwd", "fwd+bwd"):
        times = []
        for call in (eager, compiled):
            if name == "fwd":
                with torch.no_grad():
                    times.append(best_ms(lambda call=call: call(x, kernels), repeats, device))
            else:
                times.append(
                    best_ms(lambda call=call: _backward(call, x, kernels, weight), repeats, device)
                )
        roof = 1e3 * traffic[name] / bandwidth
        print(f"{name:<10}{roof:>12.1f}{times[0]:>10.1f}{times[1]:>12.1f}{times[1] / roof:>15.1f}x")


def _allocator() -> str:
    """How large freed blocks come back in this run: 4 KB page faults each time, or not."""
    if os.environ.get("THP_MEM_ALLOC_ENABLE") == "1":
        return "huge pages (THP_MEM_ALLOC_ENABLE=1)"
    if os.environ.get("MALLOC_MMAP_MAX_") == "0" and "MALLOC_TRIM_THRESHOLD_" in os.environ:
        return "freed blocks kept (MALLOC_MMAP_MAX_=0)"
    return "default (glibc unmaps freed blocks > 32 MB: fresh 4 KB pages per tensor)"


def _backward(call, x, kernels, grad_out) -> None:
    """Forward and backward with ``grad_out`` as the output gradient: no loss in the timing,
    and fresh gradients (as after ``zero_grad(set_to_none=True)``), not accumulated ones."""
    x.grad = kernels.grad = None
    call(x, kernels).backward(grad_out)


def models(repeats: int, device: str, names: list[str]) -> None:
    """Parameters and ms per 1238x374 image of every registered restorer (or ``names``)."""
    print(f"restorers, ms per {WIDTH}x{HEIGHT} image (inference), {device}")
    print(f"{'model':<14}{'params':>12}{'ms':>10}")
    times = {}
    for name in names:
        model = kpn.create_model(name).to(device).eval()
        params = sum(p.numel() for p in model.parameters())
        times[name] = ms_per_image(model, (HEIGHT, WIDTH), device, repeats)
        print(f"{name:<14}{params:>12,}{times[name]:>10.1f}", flush=True)
    pairs = (("dlkpn_t", "kpn_t"), ("dlkpn_s", "kpn_s"), ("dlkpn_base", "kpn_efderain"))
    ratios = [f"{a} / {b} = {times[a] / times[b]:.2f}" for a, b in pairs if {a, b} <= set(times)]
    if ratios:
        print(f"{'   '.join(ratios)}   (target <= 1.3)")


# Where the restorers convert their convs' input; patched to the identity for the NCHW rows.
LAYOUT_SITES = ("kpn.models.blocks.channels_last_on_cpu", "kpn.models.prenet.channels_last_on_cpu")


def layout(repeats: int, names: list[str]) -> None:
    """CPU inference per image with the channels-last convs and with everything NCHW."""
    print(f"restorers, ms per {WIDTH}x{HEIGHT} image (CPU inference), best of {repeats}")
    print(f"{'model':<10}{'NCHW':>10}{'channels-last convs':>22}{'speed-up':>10}")
    times = {}
    for name in names:
        model = kpn.create_model(name).eval()
        row = {"nchw": float("inf"), "fast": float("inf")}
        ms_per_image(model, (HEIGHT, WIDTH), repeats=1)  # the warm-up, once
        for _ in range(repeats):  # interleaved: the machine's drift hits both alike
            for key in row:
                with ExitStack() as stack:
                    if key == "nchw":
                        for site in LAYOUT_SITES:
                            stack.enter_context(mock.patch(site, lambda t: t))
                    ms = ms_per_image(model, (HEIGHT, WIDTH), repeats=1, warmup=False)
                    row[key] = min(row[key], ms)
        times[name] = row
        speedup = row["nchw"] / row["fast"]
        print(f"{name:<10}{row['nchw']:>10.1f}{row['fast']:>22.1f}{speedup:>9.2f}x")
    if {"dlkpn_t", "kpn_t"} <= set(times):
        a, b = times["dlkpn_t"], times["kpn_t"]
        nchw, fast = a["nchw"] / b["nchw"], a["fast"] / b["fast"]
        print(f"dlkpn_t / kpn_t: NCHW {nchw:.2f}, channels-last convs {fast:.2f}")


def onnx_rows(repeats: int, names: list[str]) -> None:
    """Eager torch vs ONNX Runtime, ms per 1238x374 image, the same CPU threads."""
    from kpn.export import export_onnx, ms_per_image_onnx

    threads = torch.get_num_threads()
    print(f"eager torch vs ONNX Runtime (CPU, {threads} threads), ms per {WIDTH}x{HEIGHT} image")
    print(f"{'model':<10}{'torch':>10}{'onnxrt':>10}{'speed-up':>10}{'max err':>10}")
    image = torch.rand(1, 3, HEIGHT, WIDTH)
    for name in names:
        model = kpn.create_model(name).eval()
        with tempfile.TemporaryDirectory() as tmp:
            report = export_onnx(model, f"{tmp}/{name}.onnx", size=(HEIGHT, WIDTH))
            onnx_ms = ms_per_image_onnx(f"{tmp}/{name}.onnx", image, threads, repeats)
        torch_ms = ms_per_image(model, (HEIGHT, WIDTH), "cpu", repeats, image)
        ratio, error = torch_ms / onnx_ms, report["max_abs_error"]
        print(f"{name:<10}{torch_ms:>10.1f}{onnx_ms:>10.1f}{ratio:>9.2f}x{error:>10.1e}")


def _restore_photo(name: str, tile: int | None, size: tuple[int, int]) -> tuple[float, float]:
    """Seconds and peak resident GiB of restoring one ``size`` photo (run in a fresh process)."""
    from kpn.inference import restore

    model = kpn.create_model(name).eval()
    photo = torch.rand(1, 3, *size)
    start = time.perf_counter()
    restore(model, photo, tile=tile, overlap=32, batch=1)
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # Linux: KiB
    return time.perf_counter() - start, peak_kib / 2**20


def tiled_rows(name: str = "dlkpn_t", size: tuple[int, int] = (3000, 4000)) -> None:
    """Whole-image vs tiled restoration of a large photo: time and peak memory."""
    print(f"{name} on a {size[1]}x{size[0]} photo, each case in a fresh process")
    print(f"{'how':<22}{'s':>8}{'peak GiB':>10}")
    context = multiprocessing.get_context("spawn")
    for tile in (None, 512):
        with context.Pool(1) as pool:
            seconds, gib = pool.apply(_restore_photo, (name, tile, size))
        how = "whole image" if tile is None else f"tiles {tile}, overlap 32"
        print(f"{how:<22}{seconds:>8.1f}{gib:>10.2f}", flush=True)


TRAINING_VARIANTS = {  # the ablation's rows: registry name, keyword arguments
    "kpn_t (EfDeRain)": ("kpn_t", {}),
    "kpn_t + gain/offset": ("kpn_t", {"affine": True, "global_context": True}),
    "dlkpn_t, plain layers": ("dlkpn_t", {"affine": False}),
    "dlkpn_t": ("dlkpn_t", {}),
}


def training_steps(repeats: int, device: str, size=(96, 320), batch: int = 4) -> None:
    """ms per restorer training step (forward, loss, backward, fused Adam) on one rained batch.

    Columns: float32, bf16 autocast, channels-last (float32), torch.compile (float32), as the
    trainers' --amp, --channels-last and --compile run them (compile time excluded: warm-up).
    """
    torch.manual_seed(0)
    clean = torch.rand(batch, 3, *size, device=device)
    rainy = (clean * 0.7 + 0.2).clamp(0, 1)
    print(f"restorer training step, batch {batch} x {size[0]}x{size[1]}, {device}")
    print(f"{'variant':<24}{'fp32 ms':>10}{'bf16 ms':>10}{'ch-last ms':>12}{'compile ms':>12}")
    base = None
    for label, (name, kwargs) in TRAINING_VARIANTS.items():
        row = []
        for amp, channels_last, compiled in (
            ("off", False, False),
            ("bf16", False, False),
            ("off", True, False),
            ("off", False, True),
        ):
            model = prepare_model(kpn.create_model(name, **kwargs).to(device), channels_last)
            call = torch.compile(model) if compiled else model
            recipe, precision = kpn.recipe(name), Precision(amp, torch.device(device).type)
            optimizer = recipe.build_optimizer(
                model.parameters(), **fused_optimizer_options(device)
            )
            x = rainy.contiguous(memory_format=torch.channels_last) if channels_last else rainy

            def step(call=call, optimizer=optimizer, precision=precision, recipe=recipe, x=x):
                with precision.autocast():
                    stages = forward_stages(call.train(), x)
                loss = recipe.loss({k: v.float() for k, v in stages.items()}, clean, None, None)
                optimizer.zero_grad(set_to_none=True)
                precision.backward_and_step(loss, optimizer)

            row.append(best_ms(step, repeats, device))
        base = base or row[0]
        cells = "".join(f"{ms:>10.1f}" for ms in row[:2]) + f"{row[2]:>12.1f}{row[3]:>12.1f}"
        print(f"{label:<24}{cells}  (fp32 {row[0] / base:.2f}x kpn_t)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-models", action="store_true")
    parser.add_argument("--only-training", action="store_true", help="just the training steps")
    parser.add_argument(
        "--models", nargs="+", default=kpn.list_models(), help="restorers to time (default: all)"
    )
    parser.add_argument("--only-models", action="store_true", help="just the restorer table")
    parser.add_argument("--only-deploy", action="store_true", help="ONNX Runtime and tiling")
    parser.add_argument(
        "--only-roofline", action="store_true", help="the filter, eager and compiled, vs memory"
    )
    parser.add_argument(
        "--only-layout", action="store_true", help="CPU inference, NCHW vs channels-last convs"
    )
    args = parser.parse_args()
    print(f"threads={torch.get_num_threads()}")
    if args.only_layout:
        return layout(args.repeats, ["kpn_t", "dlkpn_t", "prn_r"])
    if args.only_roofline:
        return roofline(args.repeats, args.device)
    if args.only_deploy:
        onnx_rows(args.repeats, ["kpn_t", "dlkpn_t", "dlkpn_s"])
        return tiled_rows()
    if args.only_models:
        return models(args.repeats, args.device, args.models)
    training_steps(args.repeats, args.device)
    if args.only_training:
        return
    for batch in (1, 4):
        for image_grad in (True, False):
            filtering(batch, args.repeats, args.device, image_grad)
    if not args.skip_models:
        models(args.repeats, args.device, args.models)


if __name__ == "__main__":
    main()
