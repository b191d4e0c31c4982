"""Probe: does the rain gate see more with a max over the image than with the mean?

    python kpn/weights/probe_gate_pooling.py mean wide 800
    python kpn/weights/probe_gate_pooling.py max wide 800
    python kpn/weights/probe_gate_pooling.py max drops 300 shipped   # from the shipped gate
    python kpn/weights/probe_gate_pooling.py max drops 400 residual  # sees x and Om - x

Trains a :class:`kpn.RainGate` alone (binary cross-entropy, clean against
rained, batch 8 of 160x512 scenes and dead leaves, colour-jittered, Adam 1e-3 cosine) with the
given pooling (or, with ``shipped``, fine-tunes the shipped dlkpn_t's gate; with ``residual``,
a fresh gate that also sees what the shipped layer 1 changes, ``Om - x``), then prints its
probability on scikit-image's photos, clean and rained by RCFLane,
kornia and albumentations (``examples/eval_real_photos.py``'s draws). About 10 min on one core.
"""

import sys
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from kpn import RainGate


class ResidualGate(nn.Module):
    """A rain gate fed the image and the shipped dlkpn_t's layer-1 change ``Om - x`` (frozen)."""

    def __init__(self, pool: str) -> None:
        super().__init__()
        import kpn

        self.layer1 = kpn.create_model("dlkpn_t", pretrained=True).layer1.requires_grad_(False)
        self.gate = RainGate(channels=6, pool=pool)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits that each sample of ``x`` is degraded."""
        with torch.no_grad():
            change = self.layer1.eval()(x) - x
        return self.gate(torch.cat([x, change], dim=1))


def train_gate(gate: nn.Module, rain_name: str, steps: int) -> None:
    """BCE of ``gate`` on batches of 6 scenes and 2 dead-leaves images, half of them rained."""
    from depth.data import LaneScenes
    from kpn.textures import DeadLeaves
    from kpn.train import clean_jitter
    from rainaug import RCFLaneAug

    crop = (160, 512)
    scenes, leaves = LaneScenes(10**6, crop, 1), DeadLeaves(10**6, crop, 2)
    rain, jitter = RCFLaneAug.from_preset(rain_name, validate=False), clean_jitter(0.8)
    optimizer = torch.optim.Adam(gate.parameters(), 1e-3)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, steps, 1e-5)
    for _ in range(steps):
        index = torch.randint(0, 10**6, (8,)).tolist()
        with torch.no_grad():
            x = jitter(torch.cat([scenes.batch(index[:6])[0], leaves.batch(index[6:])[0]]))
            label = (torch.rand(8) < 0.5).float()
            x = torch.where(label.bool().view(-1, 1, 1, 1), rain(x), x)
        loss = F.binary_cross_entropy_with_logits(gate(x), label)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        schedule.step()


@torch.no_grad()
def report(gate: nn.Module, pool: str) -> None:
    """The gate's probability on each photo, clean and rained by each generator."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))
    from eval_real_photos import render_rain, skimage_photos

    gate.eval()
    photos = list(skimage_photos().values())
    for generator in ("clean", "rcflane", "kornia", "albumentations"):
        probabilities = []
        for i, photo in enumerate(photos):
            if generator != "clean":
                photo = render_rain(photo, generator, "rainkitti", 2024 + i)
            probabilities.append(f"{float(torch.sigmoid(gate(photo))):.2f}")
        print(f"{pool} pooling, {generator}: {' / '.join(probabilities)}")


def main() -> None:
    """``POOL RAIN STEPS [shipped|residual]`` from the command line: train, then report."""
    pool, rain_name, steps = sys.argv[1], sys.argv[2], int(sys.argv[3])
    torch.manual_seed(0)
    gate = ResidualGate(pool) if sys.argv[4:] == ["residual"] else RainGate(pool=pool)
    if sys.argv[4:] == ["shipped"]:
        import kpn

        gate = kpn.create_model("dlkpn_t", pretrained=True).gate.train().requires_grad_(True)
        if gate.pool != pool:
            raise ValueError(f"pool: the shipped gate pools by {gate.pool!r}, not {pool!r}")
        report(gate, f"{pool} (shipped, before)")
        gate.train()
    train_gate(gate, rain_name, steps)
    report(gate, pool)


if __name__ == "__main__":
    main()
