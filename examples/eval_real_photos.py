"""Do the restorers transfer to real photographs they never saw? Rainy and clean, restored.

    python examples/eval_real_photos.py pretrained:kpn_t pretrained:dlkpn_t [CKPT ...] \
        [--rain rainkitti] [--figure docs/real_photos.png] [--device cpu]

The photographs are scikit-image's bundled samples (astronaut, coffee, chelsea, rocket, the left
view of stereo_motorcycle: real camera images, none used in training; ``pip install
scikit-image``) or the PNG/JPEG files under ``--folder``. Each is rained with a fixed draw
scaled to its width. Reported per restorer: PSNR of the rainy input, of the restored image and
their gain, and the PSNR of the restored *clean* photo against itself (a restorer must leave
clean input alone).
"""

import argparse
from pathlib import Path

import torch
from kornia.io import ImageLoadType, load_image

from kpn.evaluation import load_restorer
from kpn.metrics import psnr
from kpn.viz import write_grid
from rainaug import preset_names, sample_preset
from rainaug.functional import rcflane

SKIMAGE_PHOTOS = ("astronaut", "coffee", "chelsea", "rocket", "stereo_motorcycle")
RAIN_SEED = 2024  # one fixed draw per photo


def skimage_photos() -> dict[str, torch.Tensor]:
    import skimage.data

    photos = {}
    for name in SKIMAGE_PHOTOS:
        image = getattr(skimage.data, name)()
        image = image[0] if isinstance(image, tuple) else image  # stereo pair: the left view
        photos[name] = torch.from_numpy(image).permute(2, 0, 1).float()[None] / 255
    return photos


def folder_photos(folder: str) -> dict[str, torch.Tensor]:
    files = sorted(p for p in Path(folder).rglob("*") if p.suffix.lower() in (".png", ".jpg"))
    return {p.stem: load_image(p, ImageLoadType.RGB32)[None] for p in files}


@torch.no_grad()
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("restorers", nargs="+", help="checkpoints or pretrained:NAME")
    parser.add_argument("--folder", help="photos to use instead of scikit-image's samples")
    parser.add_argument("--rain", default="rainkitti", choices=preset_names())
    parser.add_argument("--figure", help="write rainy | restored... | clean rows here")
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    photos = folder_photos(args.folder) if args.folder else skimage_photos()
    models = {name: load_restorer(name, args.device) for name in args.restorers}
    print("| photo | rainy PSNR | " + " | ".join(f"{m} rainy → / gain / clean →" for m in models))
    print("|---|---:|" + "---:|" * len(models))
    totals: dict[str, list[torch.Tensor]] = {m: [] for m in models}
    rows = []
    for index, (name, clean) in enumerate(photos.items()):
        clean = clean.to(args.device)
        generator = torch.Generator().manual_seed(RAIN_SEED + index)
        rainy = rcflane(clean, sample_preset(args.rain, 1, *clean.shape[-2:], generator=generator))
        base = psnr(rainy, clean)
        cells, row = [], [rainy]
        for model_name, model in models.items():
            restored, kept = model(rainy), model(clean)
            score = psnr(restored, clean)
            scores = torch.stack([score, score - base, psnr(kept, clean)])
            totals[model_name].append(scores)
            cells.append(" / ".join(f"{float(v):.2f}" for v in scores))
            row.append(restored)
        rows.append([*row, clean])
        print(f"| {name} | {float(base):.2f} | " + " | ".join(cells) + " |")
    means = [" / ".join(f"{float(v):.2f}" for v in torch.stack(t).mean(0)) for t in totals.values()]
    print("| **mean** | – | " + " | ".join(means) + " |")
    if args.figure:
        _figure(args.figure, rows)


def _figure(path: str, rows: list[list[torch.Tensor]], height: int = 200) -> None:
    """One photo per row (resized to a common height; widths cropped to the narrowest)."""
    resized = [
        [
            torch.nn.functional.interpolate(
                t, size=(height, round(t.shape[-1] * height / t.shape[-2])), mode="area"
            )
            for t in row
        ]
        for row in rows
    ]
    width = min(row[0].shape[-1] for row in resized)
    columns = [torch.cat([row[c][..., :width] for row in resized]) for c in range(len(resized[0]))]
    print(f"figure: {write_grid(path, columns)}")


if __name__ == "__main__":
    main()
