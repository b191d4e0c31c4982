"""The evaluation example runs end to end on tiny settings, on a weight card and shipped weights."""

import json
import subprocess
import sys
from pathlib import Path

import kpn
from kpn.engine import model_state, save_checkpoint
from kpn.hub.ship import ship_weights


def ship(*args, **kwargs):
    """`ship_weights` for restorers."""
    return ship_weights(*args, create=kpn.create_model, **kwargs)


ROOT = Path(__file__).resolve().parents[1]


def test_eval_restorer_reads_cards_and_times_adaptive_dlkpn(tmp_path):
    model = kpn.create_model("dlkpn_t", gate=True, gate_pool="max")
    checkpoint = save_checkpoint(tmp_path / "run", model_state(model) | {"step": 1, "config": {}})
    ship(checkpoint, "dlkpn_t", {}, tmp_path / "card")
    out = tmp_path / "rows.json"
    card = str(tmp_path / "card" / "dlkpn_t.json")
    options = ["--adaptive", "--images", "1", "--size", "32x96", "--repeats", "1"]
    script = str(ROOT / "examples" / "eval_restorer.py")
    command = [sys.executable, script, "pretrained:kpn_t", card, *options, "--json", str(out)]
    subprocess.run(command, check=True, capture_output=True, cwd=ROOT)
    rows = json.loads(out.read_text())["rows"]
    assert [row["method"].split(" [")[0] for row in rows] == [
        "rainy input", "kpn_t", "dlkpn_t (full)", "dlkpn_t (adaptive)"
    ]  # fmt: skip
    assert all(row["ms"] > 0 for row in rows[1:])
