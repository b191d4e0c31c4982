"""Kill a training run hard, or Ctrl-C it, resume: the weights equal an uninterrupted run's."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from kpn.engine import load_checkpoint

pytestmark = pytest.mark.slow  # subprocesses: run with --slow

ROOT = Path(__file__).resolve().parents[2]
STEPS = 8
ARGS = [
    "--size",
    "64x160",
    "--steps",
    str(STEPS),
    "--batch",
    "2",
    "--ckpt-every",
    "2",
    "--keep",
    "10",
    "--eval-every",
    "100",
    "--eval-size",
    "2",
    "--rain",
    "light",
    "--device",
    "cpu",
]


def command(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "examples/train_depth.py", *ARGS, "--out", str(out), *extra]


def run(out: Path, *extra: str) -> None:
    result = subprocess.run(
        command(out, *extra), cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr[-3000:]


def start_and_wait_for(out: Path, step: int) -> subprocess.Popen:
    process = subprocess.Popen(
        command(out), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    deadline = time.time() + 300
    while not (out / "checkpoints" / f"ckpt_{step:08d}.pt").exists():
        assert process.poll() is None, process.stderr.read().decode()[-3000:]
        assert time.time() < deadline, "training never reached the checkpoint"
        time.sleep(0.05)
    return process


def final_weights(out: Path) -> dict:
    return load_checkpoint(out / "checkpoints" / f"ckpt_{STEPS:08d}.pt")["state_dict"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("uninterrupted")
    run(out)
    return final_weights(out)


def assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for name in a:
        torch.testing.assert_close(a[name], b[name], rtol=0, atol=0, msg=name)


def test_sigkill_then_resume_is_exact(tmp_path, reference):
    process = start_and_wait_for(tmp_path, 4)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not (tmp_path / "checkpoints" / f"ckpt_{STEPS:08d}.pt").exists()
    run(tmp_path, "--resume", "auto")
    assert_same(final_weights(tmp_path), reference)


def test_corrupt_newest_checkpoint_falls_back_to_the_previous(tmp_path, reference):
    process = start_and_wait_for(tmp_path, 6)
    process.send_signal(signal.SIGKILL)
    process.wait()
    newest = sorted((tmp_path / "checkpoints").glob("ckpt_*.pt"))[-1]
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])  # a torn file
    run(tmp_path, "--resume", "auto")
    assert_same(final_weights(tmp_path), reference)


def test_ctrl_c_saves_then_resume_is_exact(tmp_path, reference):
    process = start_and_wait_for(tmp_path, 2)
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=120) == 0  # finishes the step, saves, exits cleanly
    saved = sorted((tmp_path / "checkpoints").glob("ckpt_*.pt"))[-1]
    assert int(saved.stem.split("_")[1]) >= 2
    if int(saved.stem.split("_")[1]) < STEPS:
        run(tmp_path, "--resume", "auto")
    assert_same(final_weights(tmp_path), reference)
    assert os.path.exists(tmp_path / "log.jsonl")
