"""Both trainers under DDP with 2 CPU processes (gloo): identical weights, averaged loss, exact
resume on every rank, Ctrl-C on one rank."""

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from subprocess import PIPE

import pytest
import torch

from kpn.engine import JsonlLogger, load_checkpoint

pytestmark = pytest.mark.slow  # subprocesses: run with --slow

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


RESTORER_ARGS = [
    "--model",
    "dlkpn_t",
    "--crop",
    "32x96",
    "--batch",
    "2",
    "--eval-every",
    "100",
    "--eval-size",
    "2",
    "--keep",
    "10",
]


def test_restorer_ddp_resume_is_exact_on_every_rank(tmp_path):
    """Rank 1's rain and noise come back from the checkpoint too: the weights match bit for bit."""
    full, resumed = tmp_path / "full", tmp_path / "resumed"
    args = [*RESTORER_ARGS, "--steps", "4", "--ckpt-every", "2"]
    torchrun("examples/train_restorer.py", full, *args)
    (resumed / "checkpoints").mkdir(parents=True)
    shutil.copy(full / "checkpoints" / "ckpt_00000002.pt", resumed / "checkpoints")
    torchrun("examples/train_restorer.py", resumed, *args, "--resume", "auto")
    a, b = (load_checkpoint(out / "checkpoints" / "ckpt_00000004.pt") for out in (full, resumed))
    assert len(a["rng_ranks"]) == 2
    for name, value in a["state_dict"].items():
        torch.testing.assert_close(b["state_dict"][name], value, rtol=0, atol=0, msg=name)


def test_ctrl_c_on_one_rank_stops_both_at_the_same_step(tmp_path):
    """SIGINT to rank 1 only: both ranks agree, rank 0 saves, both exit cleanly (no hang)."""
    port = free_port()
    args = [*RESTORER_ARGS, "--steps", "400", "--ckpt-every", "3", "--log-every", "1"]
    processes = []
    for rank in (0, 1):
        env = os.environ | {
            "OMP_NUM_THREADS": "1",
            "RANK": str(rank),
            "LOCAL_RANK": str(rank),
            "WORLD_SIZE": "2",
            "MASTER_ADDR": "127.0.0.1",
            "MASTER_PORT": str(port),
        }
        command = [sys.executable, "examples/train_restorer.py", *args, "--device", "cpu"]
        command += ["--out", str(tmp_path)]
        processes.append(
            subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=PIPE)
        )
    try:
        deadline = time.time() + 300
        while not (tmp_path / "checkpoints" / "ckpt_00000003.pt").exists():
            assert all(p.poll() is None for p in processes), processes[0].stderr.read()[-3000:]
            assert time.time() < deadline, "training never reached its first checkpoint"
            time.sleep(0.05)
        processes[1].send_signal(signal.SIGINT)
        assert [p.wait(timeout=120) for p in processes] == [0, 0]  # a hang times out here
    finally:
        for process in processes:
            process.kill()  # no-op for an exited process; a hung rank must not outlive the test
    saved = sorted((tmp_path / "checkpoints").glob("ckpt_*.pt"))[-1]
    assert 3 < load_checkpoint(saved)["step"] < 400
