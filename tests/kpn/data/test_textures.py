"""Procedural textures: lattice noise, fractal sums, bricks, dead leaves."""

import pytest
import torch

from kpn.data.textures import (
    LATTICE,
    DeadLeaves,
    brick_mortar,
    fractal_noise,
    value_noise,
)


def test_value_noise_interpolates_the_lattice():
    iu, iv = torch.meshgrid(torch.arange(5), torch.arange(7), indexing="ij")
    at_points = value_noise(iu[None].float(), iv[None].float(), 0)[0]
    assert ((at_points >= 0) & (at_points < 1)).all()
    assert at_points.unique().numel() == at_points.numel()  # distinct lattice values
    # Halfway between two lattice points along u, the bilinear value is their mean.
    mid = value_noise(torch.tensor([[[2.5]]]), torch.tensor([[[3.0]]]), 0)
    torch.testing.assert_close(mid[0, 0, 0], (at_points[2, 3] + at_points[3, 3]) / 2)
    # The lattice wraps: u and u + LATTICE give the same value; another seed another value.
    u = torch.rand(1, 4, 4) * 10
    torch.testing.assert_close(
        value_noise(u, u, 3), value_noise(u + LATTICE, u, 3), atol=1e-4, rtol=0
    )
    assert not torch.allclose(value_noise(u, u, 3), value_noise(u, u, 4))


def test_fractal_noise_fades_below_a_few_pixels():
    u = torch.rand(1, 32, 32) * 50
    near = fractal_noise(u, u.flip(-1), 1, 4.0, 3, torch.full_like(u, 0.01))
    far = fractal_noise(u, u.flip(-1), 1, 4.0, 3, torch.full_like(u, 10.0))
    assert near.abs().max() > 0.05 and near.abs().max() <= 1
    assert (far == 0).all()  # every octave finer than 2 px: nothing left to alias


def test_brick_mortar_running_bond():
    u = torch.tensor([0.01, 0.2, 0.24, 0.26])
    v = torch.tensor([0.1, 0.1, 0.3, 0.3])  # rows 0 and 1 (brick 0.5 x 0.25)
    # Row 1 is offset by half a brick: its vertical joint is at u = 0.25.
    assert brick_mortar(u, v, (0.5, 0.25), 0.03).tolist() == [1.0, 0.0, 0.0, 1.0]


def test_dead_leaves_deterministic_and_batch_independent(device):
    leaves = DeadLeaves(10, size=(32, 48), seed=2)
    (batch,) = leaves.batch([5, 1, 7], device=device)
    assert batch.shape == (3, 3, 32, 48) and batch.device.type == device.type
    assert batch.min() >= 0 and batch.max() <= 1
    torch.testing.assert_close(batch[1].cpu(), leaves[1], atol=1e-5, rtol=0)
    assert not torch.equal(leaves[1], DeadLeaves(10, size=(32, 48), seed=3)[1])
    with pytest.raises(IndexError, match="index"):
        leaves[10]
    with pytest.raises(ValueError, match="size"):
        DeadLeaves(3, size=(4, 4))


def test_dead_leaves_have_edges_at_every_scale():
    (images,) = DeadLeaves(4, size=(128, 128)).batch(range(4))
    grey = images.mean(1)
    # Mean |gradient| at 1 px and at 8 px: a scale-invariant image keeps edges at both scales.
    fine = (grey[:, :, 1:] - grey[:, :, :-1]).abs().mean()
    coarse = (grey[:, :, 8:] - grey[:, :, :-8]).abs().mean()
    assert fine > 0.01 and coarse > 2 * fine
