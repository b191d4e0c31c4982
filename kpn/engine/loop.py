"""The training loop: steps, scheduled logging, evaluation and checkpoints, Ctrl-C, NaN."""

from __future__ import annotations

import signal
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor, nn

from kpn.engine.distributed import Distributed
from kpn.engine.logs import JsonlLogger
from kpn.engine.precision import (
    Precision,
)


class StopRequest:
    """Turn SIGINT (Ctrl-C) into a request the loop honours between steps.

    The first Ctrl-C lets the current step finish, so the checkpoint written on the way out
    holds a consistent state; a second one interrupts at once.
    """

    def __init__(self) -> None:
        self.requested = False
        self._previous = None

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self) -> StopRequest:
        try:
            self._previous = signal.signal(signal.SIGINT, self._handle)
        except ValueError:  # not the main thread: no handler, Ctrl-C behaves as usual
            self._previous = None
        return self

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


@dataclass
class LoopSettings:
    """The schedule of a training loop."""

    steps: int
    log_every: int
    eval_every: int
    ckpt_every: int
    skip_nonfinite: bool = False  # skip (and count) NaN/inf steps instead of stopping
    rank_logs: bool = False  # each rank logs its loss (log_rank{r}.jsonl): a DDP diagnostic

    @classmethod
    def of(cls, config: Any) -> LoopSettings:
        """The loop settings of a trainer config (fields of the same names)."""
        return cls(**{name: getattr(config, name) for name in cls.__dataclass_fields__})


def run_loop(
    step: int,
    settings: LoopSettings,
    compute_loss: Callable[[int], Tensor],
    optimizer: torch.optim.Optimizer,
    scheduler,
    dist: Distributed,
    logger: JsonlLogger,
    evaluate: Callable[[int], None],
    save: Callable[[int], None],
    progress=None,
    model: nn.Module | None = None,
    precision: Precision | None = None,
) -> int:
    """The training loop both trainers share; returns the step it stopped at.

    Per step: loss, backward, optimiser and scheduler step; then rank-0 logging, evaluation and
    checkpoints on their schedules. Ctrl-C saves and stops after the current step; under DDP
    the ranks agree on it at the next scheduled step (at most ``log_every`` steps later), so a
    signal to one rank stops them all at the same step and none waits in a collective. ``save``
    is called on every rank (it may gather state from all of them); rank 0 writes.

    The per-step path never waits for the device: losses are read only at logging, evaluation
    and checkpoint steps. A non-finite loss is flagged on the device and acted on at the next
    such step, before anything is saved: the run stops naming the first bad step, and the last
    checkpoint is still the last good one. ``skip_nonfinite`` must decide before each update,
    so it reads the loss every step (one host sync per step).
    """
    precision = precision or Precision()
    skipped = 0
    rank_log = JsonlLogger(logger.path.with_name(f"log_rank{dist.rank}.jsonl"), settings.rank_logs)
    first_bad = torch.full((), -1, dtype=torch.long, device=dist.device)  # first non-finite step
    with StopRequest() as stop:
        while step < settings.steps:
            loss = compute_loss(step)
            optimizer.zero_grad(set_to_none=True)
            if not settings.skip_nonfinite:
                precision.backward_and_step(loss, optimizer)
                bad = ~torch.isfinite(loss.detach()) & (first_bad < 0)
                first_bad = torch.where(bad, step, first_bad)
            elif _finite_on_all_ranks(loss, dist):
                precision.backward_and_step(loss, optimizer)
            else:
                skipped += 1
            with warnings.catch_warnings():  # a skipped step steps the schedule, not the optimiser
                warnings.filterwarnings("ignore", "Detected call of `lr_scheduler")
                scheduler.step()
            step += 1
            if progress is not None:
                progress.update(1)
            scheduled = _due(step, settings)  # the same on every rank; a Ctrl-C may not be
            alone = dist.world_size == 1
            if not scheduled and not (alone and stop.requested):
                continue
            stopping = _agree(first_bad, stop.requested, dist)
            due = scheduled | ({"save"} if stopping else set())
            if "log" in due:
                _log(step, loss, skipped, dist, logger, rank_log, scheduler, progress)
            if dist.is_main and "eval" in due:
                evaluate(step)
            if "save" in due:
                save(step)
            if stopping:
                break
    if progress is not None:
        progress.close()
    if model is not None:
        rank_log.log(step=step, rank=dist.rank, **weight_fingerprint(model))
    return step


def _due(step: int, settings: LoopSettings) -> set[str]:
    """What the schedule asks of this step besides training: a subset of {log, eval, save}."""
    last = step == settings.steps
    every = {"log": settings.log_every, "eval": settings.eval_every, "save": settings.ckpt_every}
    return {name for name, period in every.items() if step % period == 0 or last}


def _finite_on_all_ranks(loss: Tensor, dist: Distributed) -> bool:
    """True when every rank's loss is finite (one host sync)."""
    return float(dist.mean(torch.isfinite(loss.detach()).float())) == 1.0


def _agree(first_bad: Tensor, requested: bool, dist: Distributed) -> bool:
    """Raise if a loss was non-finite on any rank; else whether any rank asked to stop.

    One host sync; under DDP one all-reduce (max) of both flags, so every rank decides alike.
    """
    flags = torch.stack([first_bad, torch.tensor(int(requested), device=first_bad.device)])
    if dist.world_size > 1:
        torch.distributed.all_reduce(flags, op=torch.distributed.ReduceOp.MAX)
    bad_step, stop = flags.tolist()
    if bad_step >= 0:
        raise FloatingPointError(
            f"step {bad_step}: the loss is not finite on some rank; stopping before the weights "
            "are saved, so the last checkpoint is the last good one (--skip-nonfinite skips "
            "such steps instead)"
        )
    return bool(stop)


def weight_fingerprint(model: nn.Module) -> dict[str, float]:
    """Sum and sum of squares of all weights (float64): equal on every rank of a healthy DDP run."""
    values = [p.detach().double() for p in model.parameters()]
    return {
        "weight_sum": float(sum(v.sum() for v in values)),
        "weight_sq": float(sum((v * v).sum() for v in values)),
    }


def _log(step, loss, skipped, dist, logger, rank_log, scheduler, progress) -> None:
    own = float(loss.detach())
    mean_loss = float(dist.mean(loss.detach()))
    if progress is not None:
        progress.set_postfix(loss=f"{mean_loss:.4f}")
    lr = scheduler.get_last_lr()[0]
    logger.log(step=step, loss=mean_loss, lr=lr, skipped=skipped, time=time.time())
    rank_log.log(step=step, loss=own, rank=dist.rank)
