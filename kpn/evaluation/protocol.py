"""The held-out protocol for restorers: fixed scenes, fixed rain, SSIM and PSNR (Table 1/3)."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from kpn.data.rain import Layers, batch_shares, parse_rain, photoshop_layers
from kpn.metrics import psnr, ssim
from rainaug import sample_preset
from rainaug.functional import rcflane
from rainaug.photoshop import PHOTOSHOP_PRESETS, sample_photoshop

KITTI_EVAL_SIZE = (374, 1238)  # the paper times restorers on 1238 x 374 images
HELD_OUT_SEED_OFFSET = 1000  # held-out scenes: another seed family than the training scenes
HELD_OUT_RAIN_SEED = 12345  # fixed rain on the held-out set, so numbers compare across runs
# A pixel is a streak pixel where RCFLane's streak matte R reaches this (R is min-max normalised
# per image; at 0.1 a streak of brightness beta >= 0.6 changes the pixel by >= 0.06 before fog).
STREAK_LEVEL = 0.1


def held_out_scenes(factory, count: int, size: tuple[int, int], seed: int, device, **kwargs):
    """The fixed held-out scenes of a run seeded ``seed``, as one batch on ``device``.

    ``factory(count, size, seed + HELD_OUT_SEED_OFFSET)``'s whole batch, e.g. ``(clean, depth)``
    for `depth.data.LaneScenes`: another seed family than the training scenes.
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

    Examples:
        >>> clean = torch.rand(2, 3, 16, 24)
        >>> torch.equal(held_out_rain(clean), held_out_rain(clean))
        True
    """
    generator = torch.Generator().manual_seed(seed)
    params = sample_preset(preset, clean.shape[0], *clean.shape[-2:], generator=generator)
    return rcflane(clean, params, depth=depth, return_layers=return_layers)


def held_out_mixed_rain(clean: Tensor, spec: str) -> Layers:
    """The fixed evaluation rain of a ``rain`` spec: each part rains its share of the batch.

    An RCFLane part uses `held_out_rain`; a Photoshop part its own fixed draw. Keys:
    ``output``, ``rain`` and ``o1``.

    Shape:
        - clean: ``(B, 3, H, W)``; each layer ``(B, C, H, W)`` (``rain``: one channel).
    """
    parts = parse_rain(spec)
    pieces = []
    for (name, _), chunk in zip(
        parts, clean.split(batch_shares(clean.shape[0], parts)), strict=True
    ):
        if name in PHOTOSHOP_PRESETS:
            generator = torch.Generator().manual_seed(HELD_OUT_RAIN_SEED)
            params = sample_photoshop(name, chunk.shape[0], *chunk.shape[-2:], generator=generator)
            layers = photoshop_layers(chunk, params)
        else:
            layers = held_out_rain(chunk, name, return_layers=True)
        pieces.append(layers)
    return {k: torch.cat([piece[k] for piece in pieces]) for k in ("output", "rain", "o1")}


@torch.no_grad()
def quality(
    model: nn.Module | None,
    rainy: Tensor,
    clean: Tensor,
    batch: int = 4,
    streaks: Tensor | None = None,
) -> dict[str, float]:
    """SSIM and PSNR of ``model(rainy)`` against ``clean`` (of ``rainy`` itself for None).

    With ``streaks`` (boolean ``(B, 1, H, W)``, e.g. `streak_mask`) also the PSNR on the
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

    Examples:
        >>> streak_mask(torch.tensor([[[[0.0, 0.05, 0.5]]]])).tolist()
        [[[[False, False, True]]]]
    """
    return rain_layer >= level
