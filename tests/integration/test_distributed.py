"""Both trainers under torchrun with 2 CPU processes (gloo): identical weights, averaged loss."""

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from kpn.engine import JsonlLogger

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def torchrun(script: str, out: Path, *args: str) -> None:
    command = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--nproc_per_node",
        "2",
        "--master_addr",
        "127.0.0.1",
        "--master_port",
        str(free_port()),
        script,
        *args,
        "--device",
        "cpu",
        "--rank-logs",
        "--log-every",
        "1",
        "--out",
        str(out),
    ]
    env = os.environ | {"OMP_NUM_THREADS": "1"}
    result = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]


def check_ranks(out: Path, steps: int) -> None:
    logged = {r["step"]: r["loss"] for r in JsonlLogger(out / "log.jsonl").read() if "loss" in r}
    ranks = [JsonlLogger(out / f"log_rank{r}.jsonl").read() for r in (0, 1)]
    own = [{r["step"]: r["loss"] for r in records if "loss" in r} for records in ranks]
    assert sorted(logged) == list(range(1, steps + 1))
    for step, mean in logged.items():
        assert own[0][step] != own[1][step]  # each rank trains on its own shard and rain
        assert mean == pytest.approx((own[0][step] + own[1][step]) / 2, rel=1e-6)
    final = [next(r for r in reversed(records) if "weight_sum" in r) for records in ranks]
    assert final[0]["weight_sum"] == final[1]["weight_sum"]
    assert final[0]["weight_sq"] == final[1]["weight_sq"]
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["ckpt_00000003.pt"]


def test_depth_trainer_ddp(tmp_path):
    torchrun(
        "examples/train_depth.py",
        tmp_path,
        "--size",
        "64x160",
        "--steps",
        "3",
        "--batch",
        "2",
        "--eval-every",
        "100",
        "--ckpt-every",
        "3",
        "--eval-size",
        "2",
        "--rain",
        "light",
    )
    check_ranks(tmp_path, 3)


def test_restorer_trainer_ddp(tmp_path):
    torchrun(
        "examples/train_restorer.py",
        tmp_path,
        "--model",
        "dlkpn_t",
        "--crop",
        "32x96",
        "--steps",
        "3",
        "--batch",
        "2",
        "--eval-every",
        "100",
        "--ckpt-every",
        "3",
        "--eval-size",
        "2",
    )
    check_ranks(tmp_path, 3)
