"""Per-pixel filtering and restorer speed, from one run.

    python benchmarks/bench_kpn.py [--device cuda] [--repeats 3] [--skip-models]

1. ``pixel_filter_dilations`` "unfold" vs "shift" at 1238x374, C=3, K=3, dilations 1-4 (the
   KPN's call), B=1 and B=4: forward, and forward + backward with gradients for image and kernels
   (DLKPN's layer 2) or kernels only (layer 1: the image is the input); time, and the memory
   autograd keeps for backward (saved tensors, counted exactly).
2. ms per 1238x374 image (inference) of kpn_s, dlkpn_s, kpn_efderain, dlkpn_base, and the
   DLKPN / KPN ratios (target <= 1.3).
"""

from __future__ import annotations

import argparse

import torch
from benchmarks_common import best_ms

import kpn
from kpn import pixel_filter_dilations
from kpn.evaluation import ms_per_image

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


def models(repeats: int, device: str) -> None:
    times = {}
    for name in ("kpn_s", "dlkpn_s", "kpn_efderain", "dlkpn_base"):
        model = kpn.create_model(name).to(device).eval()
        times[name] = ms_per_image(model, (HEIGHT, WIDTH), device, repeats)
    print(f"restorers, ms per {WIDTH}x{HEIGHT} image, {device}")
    for name, ms in times.items():
        print(f"{name:<14}{ms:>10.1f}")
    print(
        f"dlkpn_s / kpn_s = {times['dlkpn_s'] / times['kpn_s']:.2f}   "
        f"dlkpn_base / kpn_efderain = {times['dlkpn_base'] / times['kpn_efderain']:.2f}   "
        "(target <= 1.3)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-models", action="store_true")
    args = parser.parse_args()
    print(f"threads={torch.get_num_threads()}")
    for batch in (1, 4):
        for image_grad in (True, False):
            filtering(batch, args.repeats, args.device, image_grad)
    if not args.skip_models:
        models(args.repeats, args.device)


if __name__ == "__main__":
    main()
