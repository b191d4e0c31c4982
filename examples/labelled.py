"""A figure panel labelled in the image: a crop as a picture with its caption in a box."""

from __future__ import annotations

import torch
from PIL import Image, ImageDraw, ImageFont


def label(crop: torch.Tensor, text: str, box: tuple[int, int, int] = (0, 0, 0)) -> Image.Image:
    """``crop`` ``(3, H, W)`` in [0, 1] as an RGB picture, ``text`` top left on a ``box``."""
    picture = Image.fromarray((crop.clamp(0, 1).permute(1, 2, 0) * 255).round().byte().numpy())
    draw, font = ImageDraw.Draw(picture), ImageFont.load_default(size=15)
    edge = draw.textbbox((6, 5), text, font=font)
    draw.rectangle((edge[0] - 4, edge[1] - 3, edge[2] + 4, edge[3] + 3), fill=box)
    draw.text((6, 5), text, fill=(255, 255, 255), font=font)
    return picture
