"""The paper's Table 1/3 columns for restorers: SSIM, PSNR and milliseconds per image."""

from __future__ import annotations

import time
from pathlib import Path

import torch
from torch import Tensor, nn

import kpn
from kpn.engine import load_checkpoint, load_model
from kpn.metrics import psnr, ssim
from kpn.pretrained import card, card_source, load_pretrained
from rainaug import sample_preset
from rainaug.functional import rcflane

KITTI_EVAL_SIZE = (374, 1238)  # the paper times restorers on 1238 x 374 images
HELD_OUT_SEED_OFFSET = 1000  # held-out scenes: another seed family than the training scenes
HELD_OUT_RAIN_SEED = 12345  # fixed rain on the held-out set, so numbers compare across runs
# A pixel is a streak pixel where RCFLane's streak matte R reaches this (R is min-max normalised
# per image; at 0.1 a streak of brightness beta >= 0.6 changes the pixel by >= 0.06 before fog).
STREAK_LEVEL = 0.1


def held_out_scenes(factory, count: int, size: tuple[int, int], seed: int, device, **kwargs):
    """The fixed held-out scenes of a run seeded ``seed``, as one batch on ``device``.

    ``factory(count, size, seed + HELD_OUT_SEED_OFFSET)``'s whole batch, e.g. ``(clean, depth)``
    for :class:`depth.data.LaneScenes`: another seed family than the training scenes.
    """
    scenes = factory(count, size, seed + HELD_OUT_SEED_OFFSET, **kwargs)
    return scenes.batch(range(count), device)


def held_out_rain(
    clean: Tensor,
    preset: str = "rainkitti",
    *,
    seed: int = HELD_OUT_RAIN_SEED,
    depth: Tensor | None = None,
    return_layers: bool = False,
) -> Tensor | dict[str, Tensor]:
    """The fixed evaluation rain on ``clean``: the same draw for the same batch size and size.

    Every table and held-out curve rains through this one function, so their numbers compare.

    Shape:
        - clean: ``(B, 3, H, W)``; Output: ``(B, 3, H, W)`` (or RCFLane's layers).

    Example:
        >>> clean = torch.rand(2, 3, 16, 24)
        >>> torch.equal(held_out_rain(clean), held_out_rain(clean))
        True
    """
    generator = torch.Generator().manual_seed(seed)
    params = sample_preset(preset, clean.shape[0], *clean.shape[-2:], generator=generator)
    return rcflane(clean, params, depth=depth, return_layers=return_layers)


def load_restorer(path: str | Path, device: torch.device | str = "cpu") -> nn.Module:
    """A restorer in eval mode from a checkpoint, ``pretrained:NAME`` or a card.

    ``pretrained:NAME`` is the shipped weights; a weight card ``FOLDER/NAME.json`` loads the
    weights beside it (a candidate's), SHA-256 checked like the shipped ones.
    """
    source = card_source(path)
    if source is not None:
        name, folder = source
        record = card(name, folder)
        model = kpn.MODELS.create(record["model"], **record.get("model_kwargs", {}))
        return load_pretrained(model, name, folder).to(device).eval()
    return load_model(load_checkpoint(path), kpn.MODELS).to(device).eval()


@torch.no_grad()
def ms_per_image(
    model: nn.Module,
    size: tuple[int, int] = KITTI_EVAL_SIZE,
    device: torch.device | str = "cpu",
    repeats: int = 3,
    image: Tensor | None = None,
    warmup: bool = True,
) -> float:
    """Best-of-``repeats`` inference time of one image, in milliseconds.

    ``image`` (``(1, 3, H, W)``) is timed when given: adaptive models decide on the content, so
    time them on a real (rainy) image; otherwise a random ``size`` image. ``warmup=False``
    skips the untimed first call (for models that take seconds per image, where its one-time
    costs are lost in the noise and the call itself is what a run cannot afford).
    """
    x = torch.rand(1, 3, *size, device=device) if image is None else image.to(device)
    sync = torch.cuda.synchronize if torch.device(device).type == "cuda" else (lambda: None)
    return best_ms(lambda: (model(x), sync()), repeats, warmup)


def best_ms(run, repeats: int = 3, warmup: bool = True) -> float:
    """Best-of-``repeats`` wall-clock time of ``run()`` in ms, after one warm-up call."""
    if warmup:
        run()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return 1e3 * best


@torch.no_grad()
def quality(
    model: nn.Module | None,
    rainy: Tensor,
    clean: Tensor,
    batch: int = 4,
    streaks: Tensor | None = None,
) -> dict[str, float]:
    """SSIM and PSNR of ``model(rainy)`` against ``clean`` (of ``rainy`` itself for None).

    With ``streaks`` (boolean ``(B, 1, H, W)``, e.g. :func:`streak_mask`) also the PSNR on the
    streak pixels (``psnr_streaks``) and on the rest (``psnr_rest``): whether what is left is
    the streaks or the fog and darkening around them.
    """
    if model is None:
        restored = rainy
    else:
        restored = torch.cat([model(rainy[i : i + batch]) for i in range(0, rainy.shape[0], batch)])
    scores = {"ssim": float(ssim(restored, clean)), "psnr": float(psnr(restored, clean))}
    if streaks is not None:
        scores["psnr_streaks"] = float(psnr(restored, clean, mask=streaks))
        scores["psnr_rest"] = float(psnr(restored, clean, mask=~streaks))
    return scores


def streak_mask(rain_layer: Tensor, level: float = STREAK_LEVEL) -> Tensor:
    """The pixels RCFLane's streak matte ``R`` covers by at least ``level``.

    Shape:
        - rain_layer: ``(B, 1, H, W)`` in [0, 1]; Output: boolean, the same shape.

    Example:
        >>> streak_mask(torch.tensor([[[[0.0, 0.05, 0.5]]]])).tolist()
        [[[[False, False, True]]]]
    """
    return rain_layer >= level


TABLE_HEADER = "| method | SSIM | PSNR (dB) | ms / 1238×374 image |\n|---|---:|---:|---:|"


def format_table(rows: list[dict[str, object]]) -> str:
    """A markdown table: method | SSIM | PSNR | [streaks | rest] | [clean PSNR] | ms.

    ``–`` where a row has no value. The clean column appears when any row has ``clean_psnr``:
    what the restorer does to clean input, which a restorer in front of a depth network must
    leave alone; the streak columns when any row has ``psnr_streaks`` (see :func:`quality`).
    """
    columns = [("SSIM", "ssim", 3), ("PSNR (dB)", "psnr", 2)]
    if any("psnr_streaks" in row for row in rows):
        columns += [("on streaks (dB)", "psnr_streaks", 2), ("elsewhere (dB)", "psnr_rest", 2)]
    if any("clean_psnr" in row for row in rows):
        columns.append(("clean → restored PSNR (dB)", "clean_psnr", 2))
    columns.append(("ms / 1238×374 image", "ms", 1))
    lines = [
        "| method | " + " | ".join(title for title, _, _ in columns) + " |",
        "|---|" + "---:|" * len(columns),
    ]
    for row in rows:
        cells = [str(row["method"])] + [_number(row.get(key), n) for _, key, n in columns]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _number(value: object, digits: int) -> str:
    return f"{value:.{digits}f}" if isinstance(value, float) else "–"
