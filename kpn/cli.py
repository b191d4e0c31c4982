r"""``kpn derain SRC DST`` restores every PNG/JPEG under a folder; ``kpn export`` writes ONNX.

    kpn derain rainy/ derained/ --model dlkpn_t            # the shipped weights
    kpn derain rainy/ derained/ --checkpoint runs/dlkpn/checkpoints/ckpt_00020000.pt \
        --tile 512 --overlap 32 --device cuda --mode adaptive

Outputs keep their relative paths under DST (PNG in, PNG out; JPEG in, JPEG out). The run is
resumable (existing outputs are skipped), each file is written to a temporary name and renamed,
and ``DST/manifest.jsonl`` gets one line per restored file: size, seconds, conversions (gray or
RGBA input is converted to RGB) and, in adaptive mode, whether DLKPN's layer 2 ran. Unreadable
files are reported, skipped and listed at the end, with exit code 1.

    kpn export dlkpn_t.onnx --model dlkpn_t --height 384 --width 1248   # fixed size
    kpn export dlkpn_t.onnx --model dlkpn_t --dynamic                   # any batch and size

Depth models and whole KPNDepth pipelines export with ``python -m depth.export``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import torch
from kornia.io import ImageLoadType, load_image, write_image

import kpn
from kpn.engine import CheckpointError
from kpn.export import ExportError, export_onnx
from kpn.inference import check_tiling, restore
from kpn.models import DLKPN
from kpn.zoo import load_restorer
from rainaug.folders import check_folders

SUFFIXES = (".png", ".jpg", ".jpeg")


def find_images(src: Path) -> list[Path]:
    """Every PNG/JPEG under ``src`` (recursive, sorted), as paths relative to it."""
    return sorted(p.relative_to(src) for p in src.rglob("*") if p.suffix.lower() in SUFFIXES)


def read_rgb(path: Path) -> tuple[torch.Tensor, list[str]]:
    """An image as float ``(3, H, W)`` in [0, 1], and the conversions made to get RGB."""
    image = load_image(str(path), ImageLoadType.UNCHANGED)  # (C, H, W) as stored
    if image.dtype != torch.uint8:  # e.g. 16-bit PNG: refused rather than misread as 8-bit
        raise ValueError(f"{path}: expected an 8-bit image, got {image.dtype}")
    channels = image.shape[0]
    if channels == 3:
        return image.float() / 255, []
    if channels == 1:
        return image.expand(3, -1, -1).float() / 255, ["gray -> RGB"]
    if channels == 4:
        return image[:3].float() / 255, ["RGBA -> RGB (alpha dropped)"]
    raise ValueError(f"{path}: expected 1, 3 or 4 channels, got {channels}")


def write_atomic(image: torch.Tensor, path: Path) -> None:
    """Write a ``(3, H, W)`` image in [0, 1] to a temporary name, then rename it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    pixels = (image.clamp(0, 1) * 255).round().to(torch.uint8).cpu()
    write_image(str(tmp), pixels)
    os.replace(tmp, path)


def build_model(args) -> torch.nn.Module:
    """The restorer: ``--checkpoint`` (a trainer checkpoint) or ``--model``'s shipped weights."""
    if args.checkpoint:
        model = load_restorer(args.checkpoint, args.device)
        if args.model and model.registry_name != args.model:
            raise CheckpointError(
                f"--checkpoint: holds a {model.registry_name!r} model, not {args.model!r}"
            )
    else:
        model = kpn.create_model(args.model or "dlkpn_t", pretrained=True).to(args.device)
    if args.mode and not isinstance(model, DLKPN):
        raise ValueError(f"--mode: only DLKPN models have modes, got {model.registry_name!r}")
    if args.mode:
        model.mode = args.mode
    return model.eval()


def derain_one(model, source: Path, target: Path, args) -> dict:
    """Restore one file; the manifest record."""
    start = time.perf_counter()
    image, conversions = read_rgb(source)
    image = image.to(args.device)
    adaptive = isinstance(model, DLKPN) and model.mode == "adaptive"
    runner = _Layer2Recorder(model) if adaptive else model
    restored = restore(runner, image[None], tile=args.tile, overlap=args.overlap, batch=args.batch)
    write_atomic(restored[0], target)
    record = {"file": str(target), "height": image.shape[1], "width": image.shape[2]}
    record |= {"seconds": round(time.perf_counter() - start, 4), "conversions": conversions}
    if adaptive:
        record["layer2"] = runner.used
    return record


class _Layer2Recorder(torch.nn.Module):
    """A DLKPN that remembers whether layer 2 ran on any image or tile it restored."""

    def __init__(self, model: DLKPN) -> None:
        super().__init__()
        self.model, self.used = model, False

    @property
    def gate(self) -> torch.nn.Module | None:
        """The model's rain gate: tiled restoration judges the whole image with it."""
        return self.model.gate

    def forward(self, x: torch.Tensor, **kwargs) -> torch.Tensor:
        stages = self.model(x, return_stages=True, **kwargs)
        self.used = self.used or bool(stages["used_layer2"].any())  # adaptive syncs anyway
        return stages["of"]


def derain(args) -> int:
    """The ``derain`` command; returns the exit code."""
    src, dst = check_folders(args.src, args.dst)
    check_tiling(args.tile, args.overlap)
    model = build_model(args)
    files = find_images(src)
    failed: list[str] = []
    dst.mkdir(parents=True, exist_ok=True)
    with open(dst / "manifest.jsonl", "a") as manifest:
        for relative in _progress(files, enabled=not args.quiet):
            target = dst / relative
            if target.exists():
                continue  # resumable: done in an earlier run
            try:
                record = derain_one(model, src / relative, target, args)
            except (RuntimeError, ValueError, OSError) as error:
                failed.append(f"{relative}: {error}")
                print(f"skipped {relative}: {error}", file=sys.stderr)
                continue
            manifest.write(json.dumps(record) + "\n")
            manifest.flush()
    if failed:
        print(f"{len(failed)} unreadable file(s):\n  " + "\n  ".join(failed), file=sys.stderr)
    return 1 if failed else 0


def export(args) -> int:
    """The ``export`` command: write the ONNX graph, check it, print the report."""
    args.device = "cpu"
    model = build_model(args)
    try:
        report = export_onnx(model, args.out, size=(args.height, args.width), dynamic=args.dynamic)
    except ImportError as error:  # onnx and onnxscript come with the [export] extra
        raise ValueError(f"export needs the [export] extra ({error})") from error
    print(json.dumps(report))
    if not report["checked"]:
        print("not checked: onnxruntime is not installed (pip install kpndepth[export])")
    return 0


def _progress(files: list[Path], enabled: bool):
    """A tqdm bar over ``files`` when tqdm is installed (the [examples] extra) and wanted."""
    if enabled:
        try:
            from tqdm import tqdm
        except ImportError:
            return files
        return tqdm(files, desc="derain", unit="image")
    return files


def parser() -> argparse.ArgumentParser:
    """The ``kpn`` command line."""
    top = argparse.ArgumentParser(prog="kpn", description="KPN/DLKPN restorers.")
    commands = top.add_subparsers(dest="command", required=True)
    run = commands.add_parser("derain", help="restore every PNG/JPEG under SRC into DST")
    run.add_argument("src")
    run.add_argument("dst")
    run.add_argument("--model", choices=kpn.list_models(), help="variant (default dlkpn_t)")
    run.add_argument("--checkpoint", help="a trainer checkpoint instead of shipped weights")
    run.add_argument("--tile", type=int, help="tile size for large images (default: whole)")
    run.add_argument("--overlap", type=int, default=32, help="pixels shared by tiles")
    run.add_argument("--batch", type=int, default=4, help="tiles per model call")
    run.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    run.add_argument("--mode", choices=("full", "single", "adaptive"), help="DLKPN's mode")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    out = commands.add_parser(
        "export",
        help="write a restorer as an ONNX graph, checked with onnxruntime",
        description="Export a restorer to ONNX (needs the [export] extra). DLKPN exports in "
        "modes 'full' and 'single'; 'adaptive' decides from the data whether layer 2 runs, which "
        "an ONNX graph cannot express: export both and choose at run time.",
    )
    out.add_argument("out", help="the .onnx file")
    out.add_argument("--model", choices=kpn.list_models(), help="variant (default dlkpn_t)")
    out.add_argument("--checkpoint", help="a trainer checkpoint instead of shipped weights")
    out.add_argument("--mode", choices=("full", "single"), help="DLKPN's mode (default full)")
    out.add_argument("--height", type=int, default=384, help="input height (example if dynamic)")
    out.add_argument("--width", type=int, default=1248, help="input width (example if dynamic)")
    out.add_argument("--dynamic", action="store_true", help="free batch, height and width")
    return top


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``kpn`` console script."""
    args = parser().parse_args(argv)
    try:
        return derain(args) if args.command == "derain" else export(args)
    except (ValueError, CheckpointError, ExportError) as error:
        print(f"kpn {args.command}: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
