"""Per-pixel filtering and restorer speed, from one run.

    python benchmarks/bench_kpn.py [--device cuda] [--repeats 3] [--skip-models] [--only-training]
    python benchmarks/bench_kpn.py --only-models [--models prn_r drsformer_t ...]

1. ms per training step (batch 4 x 96x320) of the restorer ablation's variants, in float32,
   bf16 autocast and channels-last: the basis of the ablation's equal-wall-clock comparison.
2. ``pixel_filter_dilations`` "unfold" vs "shift" at 1238x374, C=3, K=3, dilations 1-4 (the
   KPN's call), B=1 and B=4: forward, and forward + backward with gradients for image and kernels
   (DLKPN's layer 2) or kernels only (layer 1: the image is the input); time, and the memory
   autograd keeps for backward (saved tensors, counted exactly).
3. parameters and ms per 1238x374 image (inference) of every registered restorer (the KPNs,
   the PReNet family, DRSformer), and the DLKPN / KPN ratios (target <= 1.3).
"""

from __future__ import annotations

import argparse

import torch
from benchmarks_common import best_ms

import kpn
from kpn import pixel_filter_dilations
from kpn.engine import Precision, fused_optimizer_options, prepare_model
from kpn.evaluation import ms_per_image
from kpn.train import forward_stages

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
    for impl in ("unfold", "shift"):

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


TRAINING_VARIANTS = {  # the ablation's rows: registry name, keyword arguments
    "kpn_t (EfDeRain)": ("kpn_t", {}),
    "kpn_t + gain/offset": ("kpn_t", {"affine": True, "global_context": True}),
    "dlkpn_t, plain layers": ("dlkpn_t", {"affine": False}),
    "dlkpn_t": ("dlkpn_t", {}),
}


def training_steps(repeats: int, device: str, size=(96, 320), batch: int = 4) -> None:
    """ms per restorer training step (forward, loss, backward, fused Adam) on one rained batch.

    Columns: float32, bf16 autocast, channels-last (float32), as the trainers' --amp and
    --channels-last run them.
    """
    torch.manual_seed(0)
    clean = torch.rand(batch, 3, *size, device=device)
    rainy = (clean * 0.7 + 0.2).clamp(0, 1)
    print(f"restorer training step, batch {batch} x {size[0]}x{size[1]}, {device}")
    print(f"{'variant':<24}{'fp32 ms':>10}{'bf16 ms':>10}{'ch-last ms':>12}")
    base = None
    for label, (name, kwargs) in TRAINING_VARIANTS.items():
        row = []
        for amp, channels_last in (("off", False), ("bf16", False), ("off", True)):
            model = prepare_model(kpn.create_model(name, **kwargs).to(device), channels_last)
            recipe, precision = kpn.recipe(name), Precision(amp, torch.device(device).type)
            optimizer = recipe.build_optimizer(
                model.parameters(), **fused_optimizer_options(device)
            )
            x = rainy.contiguous(memory_format=torch.channels_last) if channels_last else rainy

            def step(model=model, optimizer=optimizer, precision=precision, recipe=recipe, x=x):
                with precision.autocast():
                    stages = forward_stages(model.train(), x)
                loss = recipe.loss({k: v.float() for k, v in stages.items()}, clean, None)
                optimizer.zero_grad(set_to_none=True)
                precision.backward_and_step(loss, optimizer)

            row.append(best_ms(step, repeats, device))
        base = base or row[0]
        cells = "".join(f"{ms:>10.1f}" for ms in row[:2]) + f"{row[2]:>12.1f}"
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
    args = parser.parse_args()
    print(f"threads={torch.get_num_threads()}")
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
