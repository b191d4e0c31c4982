"""The README's figures, from the embedded data: LaneScenes, RCFLane's layers, the mixed rain.

python examples/make_figures.py --out docs
"""

import argparse
from pathlib import Path

import torch
from kornia.io import write_image

from depth.data import LaneScenes
from depth.viz import colorize, depth_figure
from kpn.engine import parse_size
from rainaug import functional as RF
from rainaug import sample_preset


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="docs")
    parser.add_argument("--size", default="188x621", help="HxW (half of KITTI's 375x1242)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    height, width = parse_size(args.size)
    out = Path(args.out)

    images, depths = LaneScenes(4, size=(height, width), seed=args.seed).batch(range(4))
    depth_figure(out / "lane_scenes.png", [images, depths], ["image", "depth"])

    generator = torch.Generator().manual_seed(args.seed)
    params = sample_preset("rainkitti", 1, height, width, generator=generator)
    layers = RF.rcflane(images[:1], params, return_layers=True)
    tiles = [images[0], layers["rain"][0], layers["o1"][0], layers["o2"][0]]
    tiles += [layers["transmission"][0], layers["output"][0]]
    tiles = [t.expand(3, -1, -1) for t in tiles]
    grid = torch.cat([torch.cat(tiles[:3], dim=-1), torch.cat(tiles[3:], dim=-1)], dim=-2)
    write_image(out / "rcflane_layers.png", (grid * 255).round().to(torch.uint8))
    mixed = RF.rcflane(
        images, sample_preset("mixed", 4, height, width, generator=generator.manual_seed(7))
    )
    write_image(out / "mixed_rain.png", _tile(mixed))
    print(f"wrote {out / 'lane_scenes.png'} (image | depth, {colorize.__name__} log scale)")
    print(f"wrote {out / 'mixed_rain.png'} (the 'mixed' preset on the four scenes)")
    print(f"wrote {out / 'rcflane_layers.png'} (clean | rain | o1 / o2 | transmission | output)")


def _tile(images: torch.Tensor) -> torch.Tensor:
    """Four images as a 2 x 2 uint8 grid."""
    rows = [torch.cat(list(images[i : i + 2]), dim=-1) for i in (0, 2)]
    return (torch.cat(rows, dim=-2) * 255).round().to(torch.uint8)


if __name__ == "__main__":
    main()
