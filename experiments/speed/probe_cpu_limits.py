"""What bounds RCFLane on this CPU: the probes behind docs/speed.md's "what is left".

    python experiments/speed/probe_cpu_limits.py [--threads 2]

1. ``exp`` against ``exp2`` on one 1238x374 map, on 1 and on ``--threads`` threads.
2. The batched call's first calls against its steady state (the benchmark's warm-up).
3. The scatter's own ``scatter_add_`` calls in the pipeline against the same calls replayed on
   the same lists (hot in cache): memory, not torch's overhead, bounds the scatter.
4. The blend's output pass (``out = img * keep + offset`` over the batch) and its bandwidth.
5. The numpy path's costs outside ``rcflane``: the uint8 transposes and casts, the drawing.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from bench_rainaug import as_batch, make_images

from rainaug import RCFLaneAug, memory


def ms(fn, repeats: int = 20) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats * 1e3


def exp_against_exp2(threads: int) -> None:
    x, out = -torch.rand(1, 1, 374, 1238) * 3, torch.empty(1, 1, 374, 1238)
    for n in sorted({1, threads}):
        torch.set_num_threads(n)
        exp, exp2 = ms(lambda: torch.exp(x, out=out)), ms(lambda: torch.exp2(x, out=out))
        print(f"1. {n} thread(s): exp {exp:.2f} ms, exp2 {exp2:.2f} ms a map")
    torch.set_num_threads(threads)


def first_calls(aug: RCFLaneAug, batch: torch.Tensor) -> None:
    times = []
    for _ in range(10):
        start = time.perf_counter()
        aug(batch)
        times.append((time.perf_counter() - start) * 1e3)
    print("2. batched call, calls 1-10:", " ".join(f"{t:.0f}" for t in times), "ms")


def scatter_in_pipeline_and_replayed(aug: RCFLaneAug, batch: torch.Tensor) -> None:
    calls, seconds = [], [0.0]
    scatter_add = torch.Tensor.scatter_add_

    def recorded(self, dim, index, src):
        calls.append((self, dim, index.clone(), src.clone()))
        start = time.perf_counter()
        result = scatter_add(self, dim, index, src)
        seconds[0] += time.perf_counter() - start
        return result

    torch.Tensor.scatter_add_ = recorded
    try:
        aug(batch)
    finally:
        torch.Tensor.scatter_add_ = scatter_add
    replayed = sum(ms(lambda c=c: scatter_add(*c)) for c in calls)
    print(
        f"3. scatter_add_: {seconds[0] * 1e3:.1f} ms in the pipeline, {replayed:.1f} ms replayed"
        f" hot ({len(calls)} calls)"
    )


def blend_output_pass() -> None:
    img, out = torch.rand(8, 3, 374, 1238), memory.empty((8, 3, 374, 1238), torch.float32)
    keep, offset = torch.rand(8, 1, 374, 1238), torch.rand(8, 1, 374, 1238)

    def output_pass():
        for i in range(len(img)):
            torch.addcmul(offset[i], img[i], keep[i], out=out[i])

    taken = ms(output_pass, 10)
    moved = (img.nbytes + out.nbytes + keep.nbytes + offset.nbytes) / 1e9
    print(f"4. blend output pass: {taken:.1f} ms a batch of 8, {moved / taken * 1e3:.1f} GB/s")


def numpy_path_costs(aug: RCFLaneAug, image: np.ndarray) -> None:
    planar = torch.from_numpy(np.array(image.transpose(2, 0, 1), order="C"))
    out = torch.rand(3, *image.shape[:2])
    costs = {
        "uint8 HWC->CHW copy": lambda: np.array(image.transpose(2, 0, 1), order="C"),
        "to float, /255": lambda: planar.float().div_(255),
        "*255, round, to uint8": lambda: out.mul(255).round_().numpy().astype(np.uint8),
        "uint8 CHW->HWC (np.stack)": lambda: np.stack(planar.numpy(), axis=-1),
        "drawing the parameters": lambda: aug.forward_parameters((1, 3, *image.shape[:2])),
    }
    for name, fn in costs.items():
        print(f"5. {name}: {ms(fn, 50):.2f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    images = make_images(8)
    aug, batch = RCFLaneAug.from_preset("rainkitti"), as_batch(images, "cpu")
    exp_against_exp2(args.threads)
    first_calls(aug, batch)
    scatter_in_pipeline_and_replayed(aug, batch)
    blend_output_pass()
    numpy_path_costs(aug, images[0])


if __name__ == "__main__":
    main()
