"""Timing shared by the benchmarks."""

from __future__ import annotations

import torch

import kpn.evaluation.timing


def best_ms(run, repeats: int, device: str) -> float:
    """Best of ``repeats`` wall-clock times of ``run()`` in ms, after one warm-up, synchronised."""
    sync = torch.cuda.synchronize if str(device).startswith("cuda") else (lambda: None)
    return kpn.evaluation.timing.best_ms(lambda: (run(), sync()), repeats)


def depth_training_step(model, optimizer, images, depths):
    """One LapDepth training step (forward, SILog, backward, AdamW); ``images`` may be a callable
    producing the batch inside the step (to time on-the-fly rain)."""
    from depth import silog_loss

    def step():
        batch = images() if callable(images) else images
        loss = silog_loss(model(batch), depths)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    return step
