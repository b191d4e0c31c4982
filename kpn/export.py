"""ONNX export of any image-to-image (or image-to-depth) module, checked with ONNX Runtime.

The per-pixel filter exports in its ``"conv"`` formulation (``impl="auto"`` picks it while
exporting), which ONNX Runtime runs faster than eager torch on a CPU. DLKPN exports in its
``"full"`` and ``"single"`` modes; ``"adaptive"`` decides per sample, from the data, whether layer
2 runs, and an ONNX graph has no data-dependent control flow: export ``"single"`` and ``"full"``
and choose between the two graphs in the application instead.

Needs the ``[export]`` extra (``onnx``, ``onnxscript``, ``onnxruntime``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from kpn.evaluation.timing import best_ms
from kpn.models.kpn import DLKPN

INPUT_NAME = "image"
DEFAULT_SIZE = (384, 1248)  # a KITTI frame, padded to a multiple of 16
MAX_ABS_ERROR = 1e-4


class ExportError(RuntimeError):
    """The exported graph disagrees with torch, or does not depend on its input."""


def export_onnx(
    model: nn.Module,
    path: str | Path,
    *,
    size: tuple[int, int] = DEFAULT_SIZE,
    dynamic: bool = False,
    output_name: str = "restored",
    check: bool = True,
) -> dict[str, Any]:
    """Export ``model`` (eval mode) to ONNX at ``path``; check it with ONNX Runtime if installed.

    The check runs the graph and torch on two random inputs: the outputs must agree to
    ``MAX_ABS_ERROR`` (max abs) and differ from each other (a graph that ignores its input, as a
    silently constant-folded export would, fails). With ``dynamic`` the batch, height and width
    are free (any size: the model pads to its multiple inside); otherwise they are fixed to
    batch 1 and ``size``.

    Args:
        model: the module; a DLKPN in ``"adaptive"`` mode is refused (see the module docstring).
        path: the ``.onnx`` file to write.
        size: ``(H, W)`` of the example input (the fixed size unless ``dynamic``).
        dynamic: free batch, height and width.
        output_name: the graph's output name (``"restored"``, ``"depth"``).
        check: run the ONNX Runtime comparison (skipped, and reported so, without onnxruntime).

    Returns:
        A report: ``path``, ``dynamic``, ``checked`` and, when checked, ``max_abs_error``.

    Shape:
        - The graph's input ``image``: ``(B, 3, H, W)`` float32.

    Examples:
        >>> import tempfile, kpn
        >>> with tempfile.TemporaryDirectory() as tmp:  # doctest: +SKIP
        ...     export_onnx(kpn.create_model("kpn_t"), f"{tmp}/kpn_t.onnx", size=(32, 48))
    """
    if len(size) != 2 or any(isinstance(n, bool) or not isinstance(n, int) or n < 16 for n in size):
        raise ValueError(f"size: expected (H, W), ints >= 16, got {size!r}")
    if isinstance(model, DLKPN) and model.mode == "adaptive":
        raise ValueError(
            "model: a DLKPN in 'adaptive' mode cannot be exported (its layer-2 decision "
            "depends on the data); export modes 'full' and 'single' and choose at run time"
        )
    model = model.eval()
    example = torch.rand(2 if dynamic else 1, 3, *size)  # batch 2: a size-1 dim would be fixed
    shapes = None
    if dynamic:
        dims = [torch.export.Dim(n, min=1 if n == "batch" else 8) for n in ("batch", "h", "w")]
        shapes = ({0: dims[0], 2: dims[1], 3: dims[2]},)
    with torch.no_grad():
        program = torch.onnx.export(
            model,
            (example,),
            dynamo=True,
            input_names=[INPUT_NAME],
            output_names=[output_name],
            dynamic_shapes=shapes,
            verbose=False,
        )
    program.save(str(path))
    report: dict[str, Any] = {"path": str(path), "dynamic": dynamic, "checked": False}
    if check and _onnxruntime() is not None:
        sizes = [(1, *size)] * 2 + ([(2, size[0] - 5, size[1] + 3)] if dynamic else [])
        report |= {"checked": True, "max_abs_error": check_onnx(model, path, sizes)}
    return report


def check_onnx(model: nn.Module, path: str | Path, batch_sizes: list[tuple[int, int, int]]):
    """Max abs error of the graph at ``path`` vs ``model`` on random inputs of these sizes.

    Raises `ExportError` if it exceeds ``MAX_ABS_ERROR``, if the graph has other inputs
    than ``image``, or if the first two inputs (different random images) give the same output.
    """
    ort = _onnxruntime()
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    names = [node.name for node in session.get_inputs()]
    if names != [INPUT_NAME]:
        raise ExportError(f"{path}: expected one input {INPUT_NAME!r}, got {names}")
    worst, outputs = 0.0, []
    generator = torch.Generator().manual_seed(0)
    for batch, height, width in batch_sizes:
        x = torch.rand(batch, 3, height, width, generator=generator)
        with torch.no_grad():
            expected = model(x).numpy()
        got = session.run(None, {INPUT_NAME: x.numpy()})[0]
        if got.shape != expected.shape:
            raise ExportError(f"{path}: output shape {got.shape}, torch gives {expected.shape}")
        worst = max(worst, float(np.abs(got - expected).max()))
        outputs.append(got)
    if worst > MAX_ABS_ERROR:
        raise ExportError(f"{path}: max abs error {worst:.2e} vs torch > {MAX_ABS_ERROR:.0e}")
    if len(outputs) > 1 and np.array_equal(outputs[0], outputs[1]):
        raise ExportError(f"{path}: the output does not depend on the input")
    return worst


def _onnxruntime():
    try:
        import onnxruntime
    except ImportError:
        return None
    return onnxruntime


def ms_per_image_onnx(path: str | Path, image: Tensor, threads: int, repeats: int = 3) -> float:
    """Best-of-``repeats`` ONNX Runtime time (CPU, ``threads`` intra-op threads), in ms."""
    ort = _onnxruntime()
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    feed = {INPUT_NAME: image.numpy()}
    return best_ms(lambda: session.run(None, feed), repeats)
